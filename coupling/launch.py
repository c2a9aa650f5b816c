"""Run a command on N MPI ranks with the project's one launcher (GOUGE_LAUNCHER: mpirun or
srun, coupling.liggghts.mpirun_prefix), for the Make rules of stages that run under MPI.

    python -m coupling.launch -n 2 -- python -m workflow.stages.thermal ...
"""
from __future__ import annotations

import argparse
import os
import sys

from .liggghts import LiggghtsError, clean_env, mpirun_prefix


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-n", type=int, required=True, help="ranks")
    p.add_argument("command", nargs=argparse.REMAINDER)
    a = p.parse_args(argv)
    cmd = a.command[1:] if a.command[:1] == ["--"] else a.command
    if a.n < 1 or not cmd:
        p.error("expected -n N >= 1 and a command after --")
    try:
        full = mpirun_prefix(a.n) + cmd if a.n > 1 else cmd
    except LiggghtsError as exc:
        print(f"[launch] {exc}", file=sys.stderr)
        return 1
    # a caller that initialised MPI itself (mpi4py through dolfinx) must not hand its runtime's
    # variables to the launcher, which would take them for its own
    os.execvpe(full[0], full, clean_env() if a.n > 1 else dict(os.environ))


if __name__ == "__main__":
    sys.exit(main())
