"""workflow.reference: tolerances, bounds and the README tables."""
import json

import pytest

from workflow import reference as ref


def test_compare_flags_exactly_what_leaves_its_tolerance():
    base = {"mu_steady": 0.46, "T_max_K": [400.0, 1000.0], "mass_convention": "disc", "grains": 4751}
    same = dict(base)
    assert all(r[3] for r in ref.compare(same, base))
    moved = dict(base, mu_steady=0.46 + 0.021)               # abs tolerance 0.02
    bad = {r[0] for r in ref.compare(moved, base) if not r[3]}
    assert bad == {"mu_steady"}
    inside = dict(base, mu_steady=0.46 + 0.019, T_max_K=[400.0 * 1.099, 1000.0 * 0.901])   # rel 0.1
    assert all(r[3] for r in ref.compare(inside, base))
    hot = dict(base, T_max_K=[400.0, 1000.0 * 1.11])
    assert {r[0] for r in ref.compare(hot, base) if not r[3]} == {"T_max_K"}
    assert {r[0] for r in ref.compare(dict(base, mass_convention="sphere"), base) if not r[3]} == {"mass_convention"}
    assert {r[0] for r in ref.compare(dict(base, grains=4750), base) if not r[3]} == {"grains"}


def test_bounds_hold_whatever_the_reference():
    base = {"energy_audit_rel_error": 2e-3}
    rows = ref.compare(base, base)
    assert [r[0] for r in rows if not r[3]] == ["energy_audit_rel_error"]
    assert all(r[3] for r in ref.compare({"energy_audit_rel_error": -9e-4}, base))


def test_tables_go_between_the_markers_only(tmp_path, monkeypatch):
    (tmp_path / "dry_H45").mkdir()
    (tmp_path / "dry_H45" / "summary.json").write_text(json.dumps(
        {"grains": 4751, "mu_steady": 0.4567, "mass_convention": "disc", "wall_clock_s": {"shear": 1500.0}}))
    monkeypatch.setattr(ref, "REFERENCE", tmp_path)
    readme = tmp_path / "README.md"
    readme.write_text(f"before\n{ref.BEGIN}\nold table\n{ref.END}\nafter\n")
    assert ref.write_tables(readme) == 0
    text = readme.read_text()
    assert text.startswith("before\n") and text.endswith(f"{ref.END}\nafter\n")
    assert "old table" not in text
    row = [ln for ln in text.splitlines() if ln.startswith("| dry_H45 ")][0]
    assert "| 4751 |" in row and "| 0.457 |" in row and "| 1500 |" in row


def test_the_flash_table_has_a_row_per_velocity_with_its_run_s_wall_clock(tmp_path, monkeypatch):
    for name, summary in {
        "flash_H45": {"scenes": ["flash_H45_V1", "flash_H45_V10"], "V_m_per_s": [1.0, 10.0],
                      "slip_first_melt_um": [None, 724.75], "grains_molten_final": [0, 871],
                      "melt_fraction_final": [0.0, 0.18484], "mu_steady_before_melt": [0.451, 0.4505],
                      "mu_final": [0.4335, 0.1747], "T_max_K": [1057.87, 1538.5],
                      "energy_audit_rel_error": [-3e-5, -2e-5], "inrun_vs_second_pass_V_m_per_s": [10.0, 1.0, 0.1],
                      "inrun_vs_second_pass_rel_error": [8.0e-4, 9.6e-3, 1.6e-3]},
        "flash_H45_V10": {"wall_clock_s": {"shear": 5809.5}}}.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(summary))
    monkeypatch.setattr(ref, "REFERENCE", tmp_path)
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]]
            for ln in ref.tables().splitlines() if ln.startswith("| 1 |") or ln.startswith("| 10 |")}
    assert rows["1"] == ["no melt", "0", "0.000", "0.451", "0.433", "1057.9", "-3.0e-05", "9.6e-03", "-"]
    assert rows["10"] == ["724.8", "871", "0.185", "0.451", "0.175", "1538.5", "-2.0e-05", "8.0e-04", "5810"]


def test_the_minerals_table_has_a_row_per_run_with_its_minerals_and_heat(tmp_path, monkeypatch):
    for name, summary in {
        "flash_minerals": {"scenes": ["flash_minerals_quartz", "flash_minerals_granite"], "V_m_per_s": [10.0, 10.0],
                           "slip_first_melt_um": [None, 362.5], "grains_molten_final": [0, 900],
                           "melt_fraction_final": [0.0, 0.2], "mu_steady_before_melt": [0.4395, 0.44],
                           "mu_final": [0.4466, 0.2], "T_max_K": [1337.51, 1500.0],
                           "energy_audit_rel_error": [-2.4e-5, -3e-5],
                           "melt_fraction_final_by_mineral": [{"quartz": 0.0},
                                                              {"quartz": 0.0, "biotite": 0.9, "plagioclase": 0.31}]},
        "flash_minerals_quartz": {"heat_latent_final_J": 0.0, "heat_rock_final_J": 1.06105e-06,
                                  "wall_clock_s": {"shear": 1526.5},
                                  "wall_clock_shear_all_invocations_estimate_s": 2246.5},
        "flash_minerals_granite": {"heat_latent_final_J": 6.1e-7, "heat_rock_final_J": 1.0e-06}}.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(summary))
    monkeypatch.setattr(ref, "REFERENCE", tmp_path)
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]]
            for ln in ref.tables().splitlines() if ln.startswith("| flash_minerals_")}
    assert rows["flash_minerals_quartz"] == ["no melt", "0", "0.000", "quartz 0.000", "0.440", "0.447", "1337.5",
                                             "0.00e+00", "1.06e-06", "-2.4e-05", "about 2246"]
    assert rows["flash_minerals_granite"] == ["362.5", "900", "0.200", "quartz 0.000, biotite 0.900, plagioclase 0.310",
                                              "0.440", "0.200", "1500.0", "6.10e-07", "1.00e-06", "-3.0e-05", "-"]


def test_the_clumped_dry_scenes_have_their_own_table(tmp_path, monkeypatch):
    for name, mu in (("dry_H45", 0.4567), ("dryc_H9", 0.4711)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(
            {"grains": 950 if name == "dryc_H9" else 4751, "mu_steady": mu, "mass_convention": "disc",
             "wall_clock_s": {"shear": 900.0}}))
    monkeypatch.setattr(ref, "REFERENCE", tmp_path)
    text = ref.tables()
    round_at, clumps_at = text.index("Dry gouge ("), text.index("Dry gouge of clumped grains")
    assert round_at < text.index("| dry_H45 ") < clumps_at < text.index("| dryc_H9 ")
    row = [ln for ln in text.splitlines() if ln.startswith("| dryc_H9 ")][0]
    assert "| 950 |" in row and "| 0.471 |" in row and "dryc_H9" not in text[:clumps_at]


def test_the_proxy_comparison_has_its_table_with_what_is_not_yet_run(tmp_path, monkeypatch):
    from workflow.proxy_comparison import ROWS
    figures = lambda mu, scenes: {**{key: None for key, _, _ in ROWS}, "mu_steady": mu, "scenes": scenes,
                                  "wall_clock_s": {"dry_H45": {"shear": 1969.0}, "dry_H90": {},
                                                   "kc_calibration": None, "thermal": None}}
    (tmp_path / "proxy_comparison").mkdir()
    (tmp_path / "proxy_comparison" / "summary.json").write_text(json.dumps(
        {"round": figures(0.4501, ["dry_H45", "dry_H90", "kc_calibration", "thermal_H45"]),
         "clumps": figures(0.4672, ["dryc_H45", "dryc_H90", "thermalc_H45", "thermalc_H45"]),
         "missing": ["dryc_H90"], "from_saved_summary": ["dry_H90"]}))
    monkeypatch.setattr(ref, "REFERENCE", tmp_path)
    text = ref.tables()
    assert "not yet run: dryc_H90 (n/a)" in text and "earlier machine): dry_H90;" in text
    assert "the clumped dryc_H45, dryc_H90, thermalc_H45;" in text
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]] for ln in text.splitlines()
            if ln.startswith("| ")}
    assert rows["mu_steady"] == ["0.450", "0.467"]
    assert rows["shear stage of H45 (s)"] == ["1969", "1969"] and rows["coordination, sheared"] == ["n/a", "n/a"]
