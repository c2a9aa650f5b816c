"""coupling.atomtypes: the atom types and contact coefficients the decks read, as data."""
from pathlib import Path

from conftest import ROOT
from coupling import atomtypes as at
from coupling.scene import load_scene


def scene():
    return load_scene(ROOT / "workflow" / "scenes" / "dry_H45.toml")


def test_melt_contacts_are_frictionless_and_soft_rock_ones_keep_the_scene_values():
    s = scene()
    c = at.coefficients(s, friction=0.8, rolling=0.3)
    rock = [t.id - 1 for t in at.TYPES if t.material == "rock"]
    melt = at.MELT - 1
    for a in rock:
        for b in rock:
            assert c["mu"][a][b] == 0.8 and c["mu_r"][a][b] == 0.3
            assert c["e_n"][a][b] == s["material"]["restitution"]
        for table in ("mu", "mu_r"):
            assert c[table][a][melt] == c[table][melt][a] == 0.0
        assert c["e_n"][a][melt] == s["melt"]["restitution"]
        assert c["E"][a] == s["material"]["youngs_modulus_GPa"] * 1e9
    assert c["mu"][melt][melt] == 0.0
    assert c["E"][melt] == s["melt"]["youngs_modulus_GPa"] * 1e9
    assert c["nu"][melt] == s["melt"]["poisson_ratio"]


def test_deck_holds_every_type_and_the_decks_no_table():
    text = at.deck(scene(), friction=0.8, rolling=0.3)
    n = at.N_TYPES
    lines = {ln.split()[1]: ln.split() for ln in text.splitlines() if ln.startswith("fix")}
    assert len(lines["m1"]) == 6 + n and len(lines["m2"]) == 6 + n
    for key in ("m3", "m4", "m5"):
        assert lines[key][6] == str(n) and len(lines[key]) == 7 + n * n
    assert f"group           grains type {at.GRAIN} {at.MELT}" in text
    for deck in (ROOT / "liggghts_inputs").glob("*.in"):
        body = "\n".join(ln for ln in Path(deck).read_text().splitlines() if not ln.lstrip().startswith("#"))
        assert "peratomtype" not in body and " type 1" not in body, deck.name
