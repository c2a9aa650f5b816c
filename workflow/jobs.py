"""A few long runs side by side, one per core: the sweeps of the calibration targets."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Callable


def run_parallel(jobs: list[tuple[str, Path, list[str]]], parallel: int, done: Callable[[Path], bool],
                 name: str) -> None:
    """Run each (label, folder, command) whose folder is not ``done`` yet, ``parallel`` at a
    time, its output in ``folder/run.txt`` (appended: a resumed run keeps its history).  A
    failed run stops the sweep with the tail of its output."""
    pending, running = list(jobs), []
    while pending or running:
        while pending and len(running) < parallel:
            label, d, cmd = pending.pop(0)
            if done(d):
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
                if proc.returncode != 0:
                    raise SystemExit(f"{name}: {label} failed; tail of {d / 'run.txt'}:\n"
                                     + (d / "run.txt").read_text(errors="replace")[-3000:])
                print(f"{name}: finished {label}", flush=True)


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
