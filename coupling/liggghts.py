"""Running LIGGGHTS decks: parameters through ``-var``, logs beside the outputs,
progress while it runs, the log's tail when it fails."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DECKS = ROOT / "liggghts_inputs"
INSTALL_HINT = ("LIGGGHTS was not found on PATH. Install it with `make setup` "
                "(or: apt-get install -y liggghts libliggghts-dev liggghts-doc).")


class LiggghtsError(RuntimeError):
    pass


def liggghts_binary(project: bool = False) -> str:
    """The plain Debian `liggghts`, or (project=True) build/gouge-liggghts: LIGGGHTS with the
    project's own fix styles (liggghts_ext/, built by `make setup`)."""
    exe = shutil.which(os.environ.get("LIGGGHTS", "liggghts"))
    if exe is None:
        raise LiggghtsError(INSTALL_HINT)
    if project:
        own = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
        if not own.exists():
            raise LiggghtsError(f"{own} is missing: build it with `make setup` "
                                "(needs libliggghts-dev and mpicxx)")
        return str(own)
    return exe


def read_log(path) -> str:
    """Text of a LIGGGHTS log or screen file. Not always valid UTF-8: after an ERROR line,
    LIGGGHTS-PUBLIC 3.8 prints, one time in five, a "tip of the day" through a pointer to a
    destroyed std::string (error_special.h, generate_message), i.e. arbitrary bytes. Those
    are replaced, never fatal to the reader."""
    return Path(path).read_bytes().decode("utf-8", errors="replace")


#: what LIGGGHTS' errors mean in this project's runs, for the headline of a failed stage
ERROR_HINTS = {
    "Lost atoms": "grains left the simulation box: the DEM step is too large for the contacts "
                  "(dem.timestep_s against the bound validate states), or a grain was shot through a wall",
    "Out of range atoms": "grains moved further than the neighbour lists allow in one step: the DEM step "
                          "is too large (dem.timestep_s) or the contacts blew up",
}


def explain(log_text: str, stdout: Path) -> str:
    """': <LIGGGHTS' first ERROR line> (<what it means here>)', or '' when there is none."""
    try:
        text = log_text + "\n" + read_log(stdout)
    except FileNotFoundError:
        text = log_text
    line = next((ln.strip() for ln in text.splitlines() if ln.lstrip().startswith("ERROR")), "")
    if not line:
        return ""
    hint = next((h for key, h in ERROR_HINTS.items() if key in line), "")
    return f": {line}" + (f" ({hint})" if hint else "")


def tail(path, n=30) -> str:
    try:
        lines = read_log(path).splitlines()
    except FileNotFoundError:
        return "(no log written)"
    return "\n".join(lines[-n:])


#: the MPI launchers a run may use (GOUGE_LAUNCHER, set by the Makefile's LAUNCHER)
LAUNCHERS = ("mpirun", "srun")


def mpirun_prefix(ranks: int) -> list[str]:
    """The launcher of an MPI run of ``ranks`` ranks, one setting for every MPI run of the
    project (LIGGGHTS stages, tests, benches): GOUGE_LAUNCHER=mpirun (default; ``mpirun -np``
    with the options this machine needs: root, more ranks than cores) or srun (inside a SLURM
    allocation, ``srun -n``)."""
    launcher = os.environ.get("GOUGE_LAUNCHER", "") or "mpirun"
    if launcher not in LAUNCHERS:
        raise LiggghtsError(f"GOUGE_LAUNCHER={launcher!r}: allowed: {', '.join(LAUNCHERS)} "
                            "(the Makefile's LAUNCHER)")
    if launcher == "srun":
        srun = shutil.which("srun")
        if srun is None:
            raise LiggghtsError("GOUGE_LAUNCHER=srun but srun is not found: run inside a SLURM job or use mpirun")
        return [srun, "-n", str(ranks), "--mpi=" + (os.environ.get("GOUGE_SRUN_MPI", "") or "pmix")]
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        raise LiggghtsError("mpirun not found: install openmpi-bin (make setup) or set dem.ranks = 1")
    return [mpirun, "-np", str(ranks)] + (["--allow-run-as-root"] if os.geteuid() == 0 else []) + ["--oversubscribe"]


def command(deck: str, variables: dict, log: Path, ranks: int = 1, project: bool = False,
            decks: Path = DECKS) -> list[str]:
    exe = liggghts_binary(project)
    cmd = [exe, "-in", str(decks / deck), "-log", str(log), "-screen", "none",
           "-var", "common", str(decks / "common.in")]
    for k, v in variables.items():
        # paths absolute: the run's working folder is not the caller's
        val = f"{v:.17g}" if isinstance(v, float) else str(Path(v).resolve()) if isinstance(v, Path) else str(v)
        cmd += ["-var", k, val]
    if ranks > 1:
        cmd = mpirun_prefix(ranks) + cmd
    return cmd


def clean_env() -> dict:
    """The environment without the MPI runtime's variables: a Python that has initialised
    MPI itself (mpi4py, through dolfinx) would otherwise make mpirun's ranks start as
    separate singletons."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith(("OMPI_", "PMIX_", "PMI_", "OPAL_", "HYDRA_", "MPI_LOCALRANKID"))}


_STEP = re.compile(r"^\s*(\d+)\s+\d+\s")


def _last_step(log: Path) -> int | None:
    """Step of the last thermo row in the log (rows start with: step atoms ...)."""
    try:
        with open(log, "rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - 4096))
            chunk = fh.read().decode(errors="replace").splitlines()
    except FileNotFoundError:
        return None
    for line in reversed(chunk):
        m = _STEP.match(line)
        if m:
            return int(m.group(1))
    return None


@dataclass(frozen=True)
class Include:
    """A deck file generated for one run (e.g. ``materials.in``): ``run`` writes it beside
    the deck copies and passes its path as the variable that names it."""
    name: str
    text: str


def deck_copies(cwd: Path, deck: str, keep: bool = False, generated: tuple = ()) -> Path:
    """The decks a run reads: copies in ``<cwd>/decks`` of ``deck`` and ``common.in``.

    LIGGGHTS reads its input line by line while it runs, so a run never reads
    ``liggghts_inputs/`` itself: editing a deck cannot change a run under way.  ``keep``
    (a resumed run) keeps the copies already there, so that the run reads the decks it
    started with; otherwise they are copied afresh.  ``generated`` (``Include``) files
    are written there the same way."""
    folder = Path(cwd) / "decks"
    folder.mkdir(parents=True, exist_ok=True)
    for name in (deck, "common.in"):
        if not (keep and (folder / name).exists()):
            tmp = folder / (name + ".tmp")
            shutil.copyfile(DECKS / name, tmp)
            tmp.replace(folder / name)
    for inc in generated:
        if not (keep and (folder / inc.name).exists()):
            tmp = folder / (inc.name + ".tmp")
            tmp.write_text(inc.text)
            tmp.replace(folder / inc.name)
    return folder


def prepared_command(deck: str, variables: dict, log: Path, cwd: Path, *, ranks: int = 1,
                     project: bool = False, resume: bool = False) -> list[str]:
    """The command line of a run in ``cwd``, with its decks (and the ``Include`` files among
    ``variables``) copied there first (``deck_copies``)."""
    generated = tuple(v for v in variables.values() if isinstance(v, Include))
    decks = deck_copies(cwd, deck, keep=resume, generated=generated)
    variables = {k: decks / v.name if isinstance(v, Include) else v for k, v in variables.items()}
    return command(deck, variables, log, ranks, project, decks=decks)


class RunClock:
    """The wall-clock a run has cost over all its invocations, kept in a file of its folder.

    A long run killed with its session and resumed from its restart files in the next one
    spends time in each invocation; the stage's own clock sees only the last.  Each
    ``run(..., clock=RunClock(file))`` adds an entry and updates it as it goes (at every
    progress line, so a killed invocation keeps its time up to its last ten seconds):
    ``total_s`` is what the run cost, the time lost past its last restart included."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def entries(self) -> list[float]:
        if not self.path.exists():
            return []
        try:
            return [float(x) for x in json.loads(self.path.read_text())["invocations_s"]]
        except (ValueError, KeyError, TypeError) as e:
            raise LiggghtsError(f"{self.path}: not a run clock ({e}); delete it to start the count afresh")

    def total_s(self) -> float:
        return sum(self.entries())

    def start(self) -> int:
        """A new entry at 0 s; returns its index for ``set``."""
        e = self.entries() + [0.0]
        self._write(e)
        return len(e) - 1

    def set(self, index: int, seconds: float) -> None:
        e = self.entries()
        e[index] = round(seconds, 3)
        self._write(e)

    def _write(self, entries: list[float]) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps({"invocations_s": entries}) + "\n")
        tmp.replace(self.path)


def run(deck: str, variables: dict, log: Path, *, ranks: int = 1, total_steps: int | None = None,
        label: str = "liggghts", cwd: Path | None = None, every_s: float = 10.0,
        project: bool = False, resume: bool = False, clock: RunClock | None = None) -> float:
    """Run a deck; print progress (steps, rate, time left); raise with the log tail on failure.

    The run's working folder is ``cwd`` (default: the log's folder), never the caller's:
    what LIGGGHTS drops there (``log.liggghts``, ``restart_forced_*`` on a signal) stays
    beside the run's other outputs; ``resume``: the run continues one that started in
    ``cwd`` and reads the copies of the decks it started with.  ``clock``: this invocation's
    time is added to the run's clock as it goes (``RunClock``).  Returns the wall-clock
    time of this invocation in seconds.
    """
    log = Path(log).resolve()
    cwd = Path(cwd).resolve() if cwd is not None else log.parent
    cmd = prepared_command(deck, variables, log, cwd, ranks=ranks, project=project, resume=resume)
    t0 = time.time()
    entry = clock.start() if clock is not None else None
    out = log.with_suffix(".stdout")
    with open(out, "w") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=cwd, env=clean_env())
        last_print = t0
        first = None             # (time, step) of the first step seen: a resumed run starts late
        while proc.poll() is None:
            time.sleep(0.5)
            now = time.time()
            if clock is not None and now - last_print >= every_s:
                clock.set(entry, now - t0)
            if total_steps and now - last_print >= every_s:
                step = _last_step(log)
                if step and first is None:
                    first = (now, step)
                elif step and step > first[1]:
                    rate = (step - first[1]) / (now - first[0])
                    left = (total_steps - step) / rate if rate > 0 else float("inf")
                    print(f"[{label}] step {step}/{total_steps} ({100 * step / total_steps:.1f} %), "
                          f"{rate:.0f} steps/s, {left:.0f} s left", file=sys.stderr, flush=True)
                last_print = now
    wall = time.time() - t0
    if clock is not None:
        clock.set(entry, wall)
    text = read_log(log) if log.exists() else ""
    if proc.returncode != 0 or "ERROR" in text:
        raise LiggghtsError(
            f"{label}: LIGGGHTS failed (exit {proc.returncode}){explain(text, out)}; command: {' '.join(cmd)}\n"
            f"--- tail of {log} ---\n{tail(log)}\n--- tail of {out} ---\n{tail(out, 10)}")
    return wall
