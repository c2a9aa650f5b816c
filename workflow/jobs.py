"""A few long runs side by side, one per core: the sweeps of the calibration targets."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable


def default_jobs() -> int:
    """How many runs a study may run side by side here: the CPUs of its SLURM job
    (SLURM_CPUS_PER_TASK) inside one, else the CPUs this process may run on."""
    import os
    raw = os.environ.get("SLURM_CPUS_PER_TASK", "")
    if raw.isdigit() and int(raw) > 0:
        return int(raw)
    return len(os.sched_getaffinity(0)) or 1


def run_parallel(jobs: list[tuple[str, Path, list[str]]], parallel: int, done: Callable[[Path], bool],
                 name: str) -> None:
    """Run each (label, folder, command) whose folder is not ``done`` yet, at most ``parallel``
    at a time, its output in ``folder/run.txt`` (appended: a resumed run keeps its history).
    Under ``make -j`` (a campaign) each run beyond the first takes a slot of Make's job server
    (workflow/jobserver.py), so the study never runs more jobs than Make's budget.  A failed
    run stops the sweep with the tail of its output."""
    from workflow.jobserver import JobServer
    server = JobServer()
    if server.state == "closed":
        parallel = 1
    pending, running = list(jobs), []
    try:
        while pending or running:
            while pending and len(running) < parallel:
                if running and server.state == "ok" and not server.try_acquire():
                    break                    # Make's other jobs hold the slots: wait for one
                label, d, cmd = pending.pop(0)
                if done(d):
                    if running and server.state == "ok":
                        server.release()
                    print(f"{name}: {label} already done", flush=True)
                    continue
                log = open(d / "run.txt", "a")
                running.append((label, d, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)))
                print(f"{name}: started {label}", flush=True)
            time.sleep(5)
            for item in list(running):
                label, d, proc = item
                if proc.poll() is not None:
                    running.remove(item)
                    server.release()         # a no-op for the implicit slot
                    if proc.returncode != 0:
                        raise SystemExit(f"{name}: {label} failed; tail of {d / 'run.txt'}:\n"
                                         + (d / "run.txt").read_text(errors="replace")[-3000:])
                    print(f"{name}: finished {label}", flush=True)
    finally:
        server.release_all()


def dem_run_command(d: Path, packing: Path) -> list[str]:
    """The shell command of a short run's shear, store and analyse stages in folder ``d``
    (its scene.json there, the packing given); a DEM stage whose output exists is not redone
    (a run of 100 um costs half an hour), analyse always is."""
    py = sys.executable
    return ["sh", "-c", f"( [ -f {d}/shear/manifest.json ] || {py} -m workflow.stages.shear --scene {d}/scene.json"
                        f" --packing {packing} --out {d}/shear )"
                        f" && ( [ -f {d}/store.h5 ] || {py} -m workflow.stages.store --scene {d}/scene.json"
                        f" --shear {d}/shear --out {d}/store.h5 )"
                        f" && {py} -m workflow.stages.analyse --scene {d}/scene.json --store {d}/store.h5"
                        f" --out {d}/analysis.h5"]


def prepare_run(sc: dict, d: Path, name: str) -> None:
    """Folder ``d`` with its scene ``sc``; a folder run with another scene (the defaults
    changed since) is moved aside, never reused nor deleted."""
    from coupling.scene import read_json, write_json
    old = d / "scene.json"
    if old.exists() and read_json(old) != json.loads(json.dumps(sc)):
        aside = d.with_name(f"{d.name}.stale-{time.strftime('%Y%m%d-%H%M%S')}")
        d.rename(aside)
        print(f"{name}: {d} was run with another scene; moved to {aside.name}", file=sys.stderr)
    d.mkdir(parents=True, exist_ok=True)
    write_json(d / "scene.json", sc)


def run_outputs(d: Path) -> tuple[dict, dict, dict, float]:
    """A finished run's analyse.json, store.json and shear.json (dem_run_command's stages)
    and the wall-clock of the three (s)."""
    from coupling.scene import read_json
    a, st, sh = (read_json(d / f) for f in ("analyse.json", "store.json", "shear.json"))
    return a, st, sh, round(sh["wall_clock_s"] + st["wall_clock_s"] + a["wall_clock_s"], 1)
