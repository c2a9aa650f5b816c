"""Scene validation: every bad input stops with file, key, value and what is allowed."""
import subprocess
import sys

import pytest

from conftest import ROOT
from coupling.scene import SceneError, load_scene, STAGES


def write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_all_shipped_scenes_are_valid():
    for p in sorted((ROOT / "workflow/scenes").glob("*.toml")):
        s = load_scene(p)
        assert s["name"] == p.stem
        assert set(s["scene"]["stages"]) <= set(STAGES)


def test_defaults_filled(tmp_path):
    s = load_scene(write(tmp_path, "[loading]\nslip_um = 50.0\n[analysis]\nplateau_from_um = 20.0\n"))
    assert s["loading"]["slip_um"] == 50.0
    assert s["material"]["friction"] == 0.8
    assert s["loading"]["normal_stress_MPa"] == 200.0


@pytest.mark.parametrize("text, key, value, allowed", [
    ("[loading]\nvelocity = 10.0\n", "loading.velocity", "10.0", "unknown key"),
    ("[loadings]\nslip_um = 1.0\n", "loadings", "[section]", "unknown section"),
    ("[loading]\nslip_um = 'far'\n", "loading.slip_um", "'far'", "must be a number"),
    ("[material]\nfriction = -0.1\n", "material.friction", "-0.1", "must be in [0, 5]"),
    ("[dem]\nranks = 1.5\n", "dem.ranks", "1.5", "must be an integer"),
    ("[scene]\nstages = ['pack', 'melt']\n", "scene.stages", "['pack', 'melt']", "allowed: pack"),
    ("[geometry]\nwall_wavelength_um = 3.0\n", "geometry.wall_wavelength_um", "3.0", "must divide"),
    ("[scene]\nstages = ['pack', 'store']\n", "scene.stages", "['pack', 'store']", "needs shear"),
])
def test_error_names_file_key_value_allowed(tmp_path, text, key, value, allowed):
    p = write(tmp_path, text)
    with pytest.raises(SceneError) as err:
        load_scene(p)
    msg = str(err.value)
    assert str(p) in msg
    assert f"'{key}'" in msg
    assert value in msg
    assert allowed in msg


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(write(tmp_path, "[loading\nslip_um = 1\n"))
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "nothing.toml")


def test_validate_cli_stops_before_any_stage(tmp_path):
    p = write(tmp_path, "[material]\npoisson_ratio = 0.7\n")
    out = tmp_path / "res"
    proc = subprocess.run([sys.executable, "-m", "workflow.stages.validate", str(p), "--outdir", str(out)],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2
    assert "material.poisson_ratio" in proc.stderr and "0.7" in proc.stderr and "[0, 0.49]" in proc.stderr
    assert not (out / "scene.json").exists()
