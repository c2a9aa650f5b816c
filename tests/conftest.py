import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")


#: fixtures that run LIGGGHTS: a test that uses one is slow (make test-fast leaves it out)
SLOW_FIXTURES = {"tiny", "tiny_store", "rock_run", "tiny_melt", "tiny_flash", "tiny_flash_minerals", "tiny_clumps",
                 "tiny_clumps_melt", "tiny_clumps_flash"}


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: runs LIGGGHTS, mpirun or a convergence study (left out by make test-fast)")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker("slow")


def run_stage(module, *args, check=True, env=None):
    """Run a stage CLI as the Makefile does; return the CompletedProcess."""
    proc = subprocess.run([sys.executable, "-m", f"workflow.stages.{module}", *map(str, args)],
                          cwd=ROOT, capture_output=True, text=True, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f"stage {module} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc


def run_deck(exe, deck, variables: dict, cwd, ranks: int = 1):
    """Run a LIGGGHTS deck (``-var`` per item of ``variables``) in ``cwd`` on ``ranks`` ranks, its
    log ``cwd/log``; raise with the log's tail if it fails."""
    from coupling.liggghts import clean_env, mpirun_prefix, tail
    cmd = (mpirun_prefix(ranks) if ranks > 1 else []) + [str(exe), "-in", str(deck), "-log", str(Path(cwd) / "log"),
                                                          "-screen", "none"]
    for k, v in variables.items():
        cmd += ["-var", k, str(v)]
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=clean_env())
    if proc.returncode != 0:
        raise AssertionError(f"LIGGGHTS failed:\n{tail(Path(cwd) / 'log', 8)}\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}")
    return proc


def shear_on_ranks(scene_file, packing, tmp_path, *, slip_um, sample_every_um, restart_every_um=None,
                   ranks=(1, 2)) -> dict:
    """The shear stage of a scene (its scene or dem json) from ``packing`` over ``slip_um``, on
    each rank count: {ranks: its shear folder}.  Asserts the rank count LIGGGHTS ran on and,
    on more than one, the split in x through the gouge (common.in: processors * 1 1; a split
    above the gouge would leave a rank empty and the comparison vacuous)."""
    import json
    from coupling.liggghts import read_log
    out = {}
    for n in ranks:
        scene = json.loads(Path(scene_file).read_text())
        scene["dem"]["ranks"] = n
        scene["loading"]["slip_um"] = slip_um
        scene["dem"]["sample_every_um"] = sample_every_um
        if restart_every_um is not None:
            scene["dem"]["restart_every_um"] = restart_every_um
        sc = tmp_path / f"dem{n}.json"
        sc.write_text(json.dumps(scene))
        run_stage("shear", "--scene", sc, "--packing", packing, "--out", tmp_path / f"shear{n}")
        log = read_log(tmp_path / "logs" / "shear.log")
        assert f"on {n} procs" in log
        if n > 1:
            assert f"{n} by 1 by 1 MPI processor grid" in log
        out[n] = tmp_path / f"shear{n}"
    return out


def run_mechanics(tmp_path_factory, scene: str):
    """A test scene through every mechanics stage and its summary; returns its results folder."""
    out = tmp_path_factory.mktemp(scene)
    run_stage("validate", ROOT / f"tests/scenes/{scene}.toml", "--outdir", out)
    sc, dem = out / "scene.json", out / "dem.json"      # the DEM stages read dem.json, as in the Makefile
    run_stage("pack", "--scene", dem, "--out", out / "packing.h5")
    run_stage("shear", "--scene", dem, "--packing", out / "packing.h5", "--out", out / "shear")
    run_stage("store", "--scene", dem, "--shear", out / "shear", "--out", out / "store.h5")
    run_stage("analyse", "--scene", sc, "--store", out / "store.h5", "--out", out / "analysis.h5")
    run_stage("render", "--scene", sc, "--store", out / "store.h5", "--analysis", out / "analysis.h5",
              "--out", out / "figures/index.json")
    run_stage("summary", "--scene", sc, "--out", out / "summary.json")
    return out


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """The tiny scene run through every stage once; returns its results folder."""
    return run_mechanics(tmp_path_factory, "tiny")


@pytest.fixture(scope="session")
def tiny_melt(tmp_path_factory):
    """The tiny scene with half of its central layer molten, through every mechanics stage."""
    return run_mechanics(tmp_path_factory, "tiny_melt")


@pytest.fixture(scope="session")
def tiny_flash(tmp_path_factory):
    """The tiny scene melting on the fly (in-run conduction, a low melting point), through
    every mechanics stage."""
    return run_mechanics(tmp_path_factory, "tiny_flash")


@pytest.fixture(scope="session")
def tiny_flash_minerals(tmp_path_factory):
    """The tiny flash scene with two minerals of tests/scenes/test_minerals.toml."""
    return run_mechanics(tmp_path_factory, "tiny_flash_minerals")


@pytest.fixture(scope="session")
def tiny_clumps(tmp_path_factory):
    """The tiny scene with clumped grains (issue 14), through every mechanics stage."""
    return run_mechanics(tmp_path_factory, "tiny_clumps")


@pytest.fixture(scope="session")
def tiny_clumps_melt(tmp_path_factory):
    """tiny_clumps with half of its central 3 um molten (each cluster in its clump's place)."""
    return run_mechanics(tmp_path_factory, "tiny_clumps_melt")


@pytest.fixture(scope="session")
def tiny_clumps_flash(tmp_path_factory):
    """tiny_clumps melting on the fly (tiny_flash's conduction and melting point): each clump
    that takes its latent heat becomes a cluster in its outline, in the run."""
    return run_mechanics(tmp_path_factory, "tiny_clumps_flash")
