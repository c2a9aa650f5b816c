"""The proxy comparison's trajectory scatter (workflow/proxy_comparison.py, --scatter): the
round grains' spread over packings of other seeds, and the clumps' difference in it."""
import math

import pytest

from workflow import proxy_comparison as pc


def figures(**kw):
    return {key: kw.get(key) for key, _, _ in pc.ROWS} | {"wall_clock_s": {"dry_H45": {}, "dry_H90": {},
                                                                          "kc_calibration": None, "thermal": None}}


def test_the_spread_is_the_sample_standard_deviation_and_the_difference_is_in_it():
    round_ = figures(T_std_K_V10=56.0, mu_steady=0.45, accommodation_zone_um_H90=30.0)
    others = [figures(T_std_K_V10=44.0, mu_steady=0.46), figures(T_std_K_V10=50.0, mu_steady=None)]
    clumps = figures(T_std_K_V10=38.0, mu_steady=0.46)
    sc = pc.scatter(round_, clumps, others, ["dry_H45", "dry_H45_seed2", "dry_H45_seed3"])
    assert sc["n"] == 3 and sc["runs"][0] == "dry_H45"
    t = sc["T_std_K_V10"]
    assert t["values"] == [56.0, 44.0, 50.0] and t["mean"] == pytest.approx(50.0)
    assert t["sd"] == pytest.approx(6.0)                         # sqrt(((6)^2 + (-6)^2 + 0) / (3 - 1))
    assert t["clumps_minus_round_in_sd"] == pytest.approx((38.0 - 56.0) / 6.0, abs=0.005)
    # a figure missing from one trajectory has no spread; H90's figures are not H45's
    assert "mu_steady" not in sc and "accommodation_zone_um_H90" not in sc
    assert math.isclose(sc["T_std_K_V10"]["sd"], 6.0)


def test_the_table_has_the_spread_columns_only_with_a_scatter():
    s = {"round": figures(T_std_K_V10=56.0), "clumps": figures(T_std_K_V10=38.0)}
    plain = pc.table(s)
    assert "sd over" not in plain and plain.splitlines()[0].count("|") == 4
    s["round_scatter"] = pc.scatter(s["round"], s["clumps"], [figures(T_std_K_V10=44.0)], ["a", "b"])
    text = pc.table(s)
    head, rows = text.splitlines()[0], text.splitlines()[2:]
    assert "sd over 2 packings" in head and head.count("|") == 6
    row = next(r for r in rows if r.startswith("| T std at 10 m/s"))
    assert row.split("|")[4].strip() == f"{math.sqrt(72.0):.1f}" and row.split("|")[5].strip() == "-2.1"
    assert all(r.count("|") == 6 for r in rows)


def test_the_reference_tables_say_the_spread_and_its_runs(tmp_path, monkeypatch):
    import json
    from workflow import reference as ref
    r, c = figures(T_std_K_V10=56.0), figures(T_std_K_V10=38.0)
    r["scenes"] = ["dry_H45", "dry_H90", "kc_calibration", "thermal_H45"]
    c["scenes"] = ["dryc_H45", "dryc_H90", "thermalc_H45", "thermalc_H45"]
    sc = pc.scatter(r, c, [figures(T_std_K_V10=44.0), figures(T_std_K_V10=50.0)],
                    ["dry_H45", "dry_H45_seed2", "dry_H45_seed3"])
    (tmp_path / "proxy_comparison").mkdir()
    (tmp_path / "proxy_comparison" / "summary.json").write_text(json.dumps({"round": r, "clumps": c, "round_scatter": sc}))
    monkeypatch.setattr(ref, "REFERENCE", tmp_path)
    text = ref.tables()
    assert "over 3 packings (dry_H45, dry_H45_seed2, dry_H45_seed3, `make proxy-scatter`)" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("| T std at 10 m/s"))
    assert [x.strip() for x in row.split("|")[2:6]] == ["56.0", "38.0", "6.0", "-3.0"]
