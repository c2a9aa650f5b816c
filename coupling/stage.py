"""What every stage CLI shares: arguments, timing, clean failures, atomic outputs."""
from __future__ import annotations

import argparse
import shutil
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from .liggghts import LiggghtsError
from .scene import SceneError, read_json, write_json


class StageError(RuntimeError):
    pass


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scene", required=True, type=Path, help="validated scene (results/<scene>/scene.json)")
    return p


def main(stage: str, body, argv=None, description: str = "", add_args=None, metrics_file: bool = True) -> int:
    """Parse args, run ``body(args) -> metrics dict``, write ``<out dir>/<stage>.json``
    (not with ``metrics_file=False``: a part of a stage whose metrics another part writes).

    ``metrics`` gets ``wall_clock_s`` (with the ``wall_clock_earlier_s`` the body returns
    added: the earlier invocations of a resumed stage).  Errors of the project's kinds print one clear
    message and return 1.
    """
    p = parser(description or stage)
    if add_args:
        add_args(p)
    args = p.parse_args(argv)
    t0 = time.time()
    try:
        metrics = body(args) or {}
    except (SceneError, LiggghtsError, StageError, FileNotFoundError) as exc:
        print(f"[{stage}] FAILED: {exc}", file=sys.stderr)
        return 1
    from .network import mpi_rank
    if mpi_rank() != 0:                       # a stage under mpirun: rank 0 writes its files
        return 0
    # a stage resumed after an interruption (shear) says what its earlier invocations cost
    metrics["wall_clock_s"] = round(time.time() - t0 + metrics.pop("wall_clock_earlier_s", 0.0), 3)
    if metrics_file:
        write_json(args.scene.parent / f"{stage}.json", metrics)
    print(f"[{stage}] done in {metrics['wall_clock_s']:.1f} s", file=sys.stderr)
    return 0


def load(args) -> dict:
    return read_json(args.scene)


@contextmanager
def atomic_file(path: Path):
    """Yield a temporary path; rename it to ``path`` only if the block succeeds.  The
    temporary name keeps the suffix (``name.tmp.png``), for writers that choose the format
    from it."""
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    if tmp.exists():
        tmp.unlink()
    try:
        yield tmp
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    tmp.replace(path)


#: the deck variables of the run a work folder holds (an interrupted run resumes only on the same)
RUN_FILE = "run.json"


def run_record(variables: dict, ignore=()) -> dict:
    """The deck variables as a work folder's run.json keeps them (strings), without ``ignore``
    (paths, and what may change between a run and its resumption)."""
    return {k: str(v) for k, v in variables.items() if k not in ignore}


def interrupted_folders(path: Path, variables: dict, ignore=(), needs=()):
    """The work folders ``atomic_dir(path)`` left of interrupted runs (``<path>.failed``, then
    ``<path>.tmp``) that hold the files ``needs`` and whose run.json has the same ``variables``
    (those named in ``ignore`` aside): the runs the stage may continue."""
    path = Path(path)
    want = run_record(variables, ignore)
    for cand in (path.with_name(path.name + ".failed"), path.with_name(path.name + ".tmp")):
        if all((cand / name).exists() for name in (RUN_FILE, *needs)) and \
                run_record(read_json(cand / RUN_FILE), ignore) == want:
            yield cand


@contextmanager
def atomic_dir(path: Path, resume_from: Path | None = None):
    """Yield a work folder ``<path>.tmp``; on success it replaces ``path``.

    The folder is fresh, or (``resume_from``) the folder of an interrupted run, moved there
    so that the stage can continue it.  On failure the folder is kept as ``<path>.failed``
    (logs, restart files) so that nothing computed is lost, and nothing stands under the
    final name.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    failed = path.with_name(path.name + ".failed")
    if resume_from is not None and Path(resume_from) != tmp:
        if tmp.exists():
            shutil.rmtree(tmp)
        Path(resume_from).rename(tmp)
    for p in (tmp, failed):
        if p.exists() and not (resume_from is not None and p == tmp):
            shutil.rmtree(p)
    tmp.mkdir(parents=True, exist_ok=True)
    try:
        yield tmp
    except BaseException:
        tmp.rename(failed)
        print(f"(work folder kept for inspection: {failed})", file=sys.stderr)
        raise
    if path.exists():
        shutil.rmtree(path)
    tmp.rename(path)
