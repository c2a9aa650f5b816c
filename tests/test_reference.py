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
