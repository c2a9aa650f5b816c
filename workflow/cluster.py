"""The campaign on a SLURM cluster: the same Make graph, one batch job per stage.

    python -m workflow.cluster submit --goal campaign-graph [--var CAMPAIGN=1] [--wait]
    python -m workflow.cluster wait --jobs results/campaign/slurm/jobs.json

``submit`` asks Make for its graph (``make -pq <goals>``: every file target, its prerequisites
and whether it has a recipe), keeps the targets under results/ that have a recipe and are out
of date (``make -q``), and writes one batch script per target into results/campaign/slurm/:
``make <target>`` on a compute node, with ``--dependency=afterok:`` on the jobs of its
prerequisites, ``--ntasks`` = the scene's ``[dem] ranks`` for the DEM stages (pack, shear; 1
otherwise), time and memory from the scene's ``[cluster]`` section.  It submits them in
topological order and records the job ids in jobs.json.  A failed job cancels the jobs that
depend on it (``--kill-on-invalid-dep``); the Makefile's own guards (outputs written under
temporary names) keep a failed stage from looking complete, so ``make campaign SCHEDULER=slurm``
again submits only what is still missing.  ``make report`` reads the results when they are back.
"""
from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

from coupling import pipeline
from coupling.scene import SceneError, load_cluster, load_scene, read_json, validate, write_json

ROOT = Path(__file__).resolve().parent.parent
OUT = Path("results/campaign/slurm")
DEM_STAGES = ("pack", "shear")


class ClusterError(Exception):
    pass


def _make(args: list[str], env=None, check=False, root: Path = ROOT) -> subprocess.CompletedProcess:
    cmd = [os.environ.get("MAKE", "make"), "--no-print-directory", "-C", str(root), *args]
    e = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    return subprocess.run(cmd, capture_output=True, text=True, env=env or e, check=check)


def make_graph(goals: list[str], variables: list[str], root: Path = ROOT) -> tuple[dict[str, list[str]], set[str]]:
    """Make's database for ``goals``: every file target -> its prerequisites, and the set of
    targets that have a recipe."""
    # first let Make remake the scenes' rules (validate writes scene.mk; Make then restarts and
    # would print its database twice, the first without those rules)
    _make(["-q", *goals, *variables], root=root)
    r = _make(["-pq", *goals, *variables], root=root)
    if r.returncode not in (0, 1):
        raise ClusterError(f"make -pq {' '.join(goals)} failed:\n{r.stderr[-2000:]}")
    graph: dict[str, list[str]] = {}
    recipes: set[str] = set()
    in_files = not_target = False
    current = None
    for line in r.stdout.splitlines():
        if line.startswith("# Files"):
            in_files = True
            continue
        if not in_files:
            continue
        if line.startswith("# files hash-table stats"):
            break
        if line.startswith("# Not a target:"):
            not_target = True
            continue
        if line.startswith("#  recipe to execute") and current is not None:
            recipes.add(current)
            continue
        m = re.match(r"^([^#\t\s][^:=]*?):(?![=:])\s*(.*)$", line)
        if m:
            if not_target:
                not_target, current = False, None
                continue
            current = m.group(1).strip()
            graph[current] = m.group(2).split("|")[0].split()
        elif not line.strip():
            current = None
    return graph, recipes


def job_targets(graph: dict[str, list[str]], recipes: set[str], goals: list[str]) -> list[str]:
    """The targets under results/ with a recipe reachable from ``goals`` (a phony goal such as
    campaign-graph included), prerequisites first."""
    order, seen = [], set()

    def visit(t, stack=()):
        if t in seen or t not in graph:
            return
        if t in stack:
            raise ClusterError(f"the graph has a cycle through {t}")
        for p in graph[t]:
            visit(p, stack + (t,))
        seen.add(t)
        if t.startswith("results/") and t in recipes:
            order.append(t)

    for g in goals:
        visit(g)
    return order


def out_of_date(target: str, variables: list[str], root: Path = ROOT) -> bool:
    return _make(["-q", target, *variables], root=root).returncode != 0


def scene_of(target: str) -> str | None:
    parts = Path(target).parts
    return parts[1] if len(parts) > 2 and parts[0] == "results" and parts[1] != "campaign" else None


def stage_of(target: str) -> str:
    """The stage whose output ``target`` is (thermal_rock's passes and checks count as
    thermal_rock; a study's record as study)."""
    if target.startswith("results/campaign/studies/"):
        return "study:" + Path(target).stem
    rel = "/".join(Path(target).parts[2:])
    for st in pipeline.STAGES:
        if rel == st.output:
            return st.name
    if rel.startswith("rock/"):
        return "thermal_rock"
    return Path(rel).stem


def resources(target: str) -> dict:
    """ntasks, time (min), memory (MB), partition, account of the job that makes ``target``."""
    scene = scene_of(target)
    path = ROOT / "workflow" / "scenes" / f"{scene}.toml" if scene else None
    try:
        if path is not None and path.exists():
            cl = load_cluster(path)
            ranks = int(load_scene(path)["dem"]["ranks"])
        else:
            cl = validate({}, "(defaults)")["cluster"]
            ranks = 1
    except SceneError as exc:
        raise ClusterError(str(exc)) from None
    stage = stage_of(target)
    dem = stage in DEM_STAGES
    long_job = dem or stage.startswith("study:")
    rock_pass = stage == "thermal_rock" and "/rock/" in target and not target.endswith("verify.json")
    ntasks = ranks if dem else cl["thermal_ranks"] if stage == "thermal" or rock_pass else 1
    return {"ntasks": ntasks, "cpus": cl["study_cpus"] if stage.startswith("study:") else 1, "time": cl["time_minutes"] if long_job else cl["other_time_minutes"],
            "mem": cl["memory_mb"], "partition": cl["partition"], "account": cl["account"], "stage": stage,
            "scene": scene}


def script(target: str, res: dict, deps: list[str], variables: list[str], logdir: Path, launcher: str) -> str:
    name = f"gouge:{res['scene'] or 'campaign'}:{res['stage']}"
    lines = ["#!/bin/bash", f"#SBATCH --job-name={name}", f"#SBATCH --ntasks={res['ntasks']}",
             f"#SBATCH --cpus-per-task={res['cpus']}", f"#SBATCH --time={res['time']}", f"#SBATCH --mem={res['mem']}M",
             f"#SBATCH --chdir={ROOT}", f"#SBATCH --output={logdir}/%j_{res['scene'] or 'campaign'}_{res['stage'].replace(':', '_')}.txt",
             "#SBATCH --kill-on-invalid-dep=yes"]
    if res["partition"]:
        lines.append(f"#SBATCH --partition={res['partition']}")
    if res["account"]:
        lines.append(f"#SBATCH --account={res['account']}")
    if deps:
        lines.append(f"#SBATCH --dependency=afterok:{':'.join(deps)}")
    make_vars = " ".join(shlex.quote(v) for v in variables + ([f"SCENE={res['scene']}"] if res["scene"] else []))
    lines += ["# written by workflow/cluster.py: one stage of the campaign's Make graph",
              "set -euo pipefail",
              f"echo \"[slurm] $SLURM_JOB_ID on $(hostname): {target}\"",
              f"exec make --no-print-directory {shlex.quote(target)} {make_vars} LAUNCHER={launcher}"]
    return "\n".join(lines) + "\n"


def submit(goals: list[str], variables: list[str], out: Path, launcher: str) -> list[dict]:
    for tool in ("sbatch", "squeue"):
        if subprocess.run(["which", tool], capture_output=True).returncode != 0:
            raise ClusterError(f"{tool} not found: SCHEDULER=slurm needs SLURM's client commands on this machine "
                               "(make test-cluster stands up a one-node SLURM here)")
    graph, recipes = make_graph(goals, variables)
    todo = [t for t in job_targets(graph, recipes, goals) if out_of_date(t, variables)]
    out.mkdir(parents=True, exist_ok=True)
    logdir = out / "logs"
    logdir.mkdir(exist_ok=True)
    ids: dict[str, str] = {}
    jobs = []
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n, t in enumerate(todo):
        res = resources(t)
        deps = sorted({ids[p] for p in _upstream(graph, t) if p in ids})
        text = script(t, res, deps, variables, logdir.resolve(), launcher)
        path = out / f"{stamp}_{n:03d}_{(res['scene'] or 'campaign')}_{res['stage'].replace(':', '_')}.sbatch"
        path.write_text(text)
        r = subprocess.run(["sbatch", "--parsable", str(path)], capture_output=True, text=True, cwd=ROOT)
        if r.returncode != 0:
            raise ClusterError(f"sbatch {path} failed: {r.stderr.strip()}")
        ids[t] = r.stdout.strip().split(";")[0]
        jobs.append({"target": t, "job": ids[t], "script": str(path), "after": deps, **res})
        print(f"[cluster] job {ids[t]}: {t}" + (f" (after {','.join(deps)})" if deps else ""), file=sys.stderr)
    write_json(out / "jobs.json", {"submitted": stamp, "goals": goals, "jobs": jobs})
    if not jobs:
        print("[cluster] every target is up to date: nothing submitted", file=sys.stderr)
    return jobs


def _upstream(graph, t):
    """Every target ``t`` depends on, directly or not (a job waits on the nearest submitted ones;
    waiting on all of them is the same and simpler)."""
    seen, stack = set(), list(graph.get(t, []))
    while stack:
        p = stack.pop()
        if p in seen:
            continue
        seen.add(p)
        stack.extend(graph.get(p, []))
    return seen


def wait(jobs: list[dict], poll: float = 5.0, timeout: float = 24 * 3600) -> list[dict]:
    """Wait until none of ``jobs`` is queued or running; return those whose target is still
    missing or out of date (a failed or cancelled job)."""
    ids = {j["job"] for j in jobs}
    t0 = time.time()
    while ids:
        r = subprocess.run(["squeue", "-h", "-o", "%i %T %r", "-j", ",".join(sorted(ids))], capture_output=True, text=True)
        alive = {line.split()[0] for line in r.stdout.splitlines() if line.strip()}
        if r.returncode != 0 and "Invalid job id" not in r.stderr:
            raise ClusterError(f"squeue failed: {r.stderr.strip()}")
        ids &= alive
        if not ids:
            break
        if time.time() - t0 > timeout:
            raise ClusterError(f"jobs {','.join(sorted(ids))} still in the queue after {timeout:.0f} s")
        time.sleep(poll)
    return [j for j in jobs if not (ROOT / j["target"]).exists()]


# --- make test-cluster: the demo scenes through a one-node SLURM, against the local runs ------
CHECK_SCENES = ("demo", "demo_network", "demo_rock", "demo_2ranks")
#: keys of a summary that say how long or when, not what
TIMING = ("wall_clock", "elapsed", "integration_s")
TIMING_KEYS = ("run_commit", "run_date")


def comparable(summary: dict) -> dict:
    return {k: v for k, v in summary.items()
            if not (any(t in k for t in TIMING) or k.endswith("steps_per_s") or k in TIMING_KEYS)}


def copy_checkout(dest: Path) -> None:
    """The project's files (tracked and new, not ignored; modification times kept) in ``dest``,
    with the local .venv and LIGGGHTS build linked in, so that Make there sees them up to date."""
    import shutil
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"],
                           capture_output=True, check=True).stdout
    subprocess.run(["tar", "-C", str(ROOT), "--null", "-T", "-", "-cf", "-"], input=files, check=True,
                   stdout=open(dest / "files.tar", "wb"))
    subprocess.run(["tar", "-C", str(dest), "-xf", str(dest / "files.tar")], check=True)
    (dest / "files.tar").unlink()
    (dest / ".venv").symlink_to(ROOT / ".venv")
    (dest / "build").mkdir(exist_ok=True)
    for f in ("gouge-liggghts", "libgouge_sparse.so"):
        (dest / "build" / f).symlink_to(ROOT / "build" / f)


def check(out: Path) -> int:
    """Two copies of this checkout (the same code, fresh results): one runs the scenes here
    with make, the other through sbatch; their summaries must agree key by key."""
    t0 = time.time()
    here = ROOT / "build" / "cluster_check_local"
    copy_checkout(here)
    local = {}
    for s in CHECK_SCENES:
        r = _make(["scene", f"SCENE={s}"], root=here)
        if r.returncode != 0:
            print(f"[test-cluster] the local run of {s} failed:\n{r.stdout[-1500:]}{r.stderr[-1500:]}", file=sys.stderr)
            return 1
        local[s] = read_json(here / "results" / s / "summary.json")
    t_local = time.time() - t0
    copy = ROOT / "build" / "cluster_check"
    copy_checkout(copy)
    goals = [f"results/{s}/summary.json" for s in CHECK_SCENES]
    t1 = time.time()
    # the local runs launch MPI with mpirun, the jobs with srun: the same answer either way
    cmd = [str(ROOT / ".venv" / "bin" / "python"), "-m", "workflow.cluster", "submit", "--wait",
           "--launcher", "srun", "--var", "SCENES=" + " ".join(CHECK_SCENES)]
    for g in goals:
        cmd += ["--goal", g]
    r = subprocess.run(cmd, cwd=copy, capture_output=True, text=True)
    sys.stderr.write(r.stderr)
    t_cluster = time.time() - t1
    jobs = read_json(copy / OUT / "jobs.json")["jobs"] if (copy / OUT / "jobs.json").exists() else []
    rows, ok = [], r.returncode == 0
    for s in CHECK_SCENES:
        path = copy / "results" / s / "summary.json"
        if not path.exists():
            rows.append({"scene": s, "equal": False, "differences": ["no summary.json from the cluster"]})
            ok = False
            continue
        a, b = comparable(local[s]), comparable(read_json(path))
        diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        rows.append({"scene": s, "equal": not diff, "differences": diff, "keys_compared": len(a)})
        ok &= not diff
        print(f"[test-cluster] {s}: {len(a)} keys, " + ("equal to the local run" if not diff else f"DIFFERENT: {diff}"),
              file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", {"all_equal": ok, "scenes": rows, "jobs": [{k: j[k] for k in ("job", "target", "stage", "ntasks", "after")} for j in jobs],
                                      "local_wall_clock_s": round(t_local, 1), "cluster_wall_clock_s": round(t_cluster, 1)})
    print(f"[test-cluster] {len(jobs)} SLURM jobs; " + ("every summary equals the local run's" if ok else "FAILED")
          + f" ({out / 'summary.json'})", file=sys.stderr)
    return 0 if ok else 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("submit")
    s.add_argument("--goal", action="append", required=True, help="a Make goal (repeatable)")
    s.add_argument("--var", action="append", default=[], help="a Make variable for every job, NAME=value")
    s.add_argument("--out", type=Path, default=OUT)
    s.add_argument("--launcher", default=os.environ.get("GOUGE_LAUNCHER", "mpirun") or "mpirun")
    s.add_argument("--wait", action="store_true", help="return when every job has left the queue")
    w = sub.add_parser("wait")
    w.add_argument("--jobs", type=Path, default=OUT / "jobs.json")
    c = sub.add_parser("check", help="make test-cluster: the demo scenes through SLURM against local runs")
    c.add_argument("--out", type=Path, default=Path("results/test_cluster"))
    a = p.parse_args(argv)
    if a.cmd == "check":
        return check(a.out)
    try:
        if a.cmd == "submit":
            jobs = submit(a.goal, a.var, a.out, a.launcher)
            if not a.wait:
                print(f"[cluster] {len(jobs)} jobs submitted ({a.out / 'jobs.json'}); `make report` when they are done",
                      file=sys.stderr)
                return 0
        else:
            jobs = read_json(a.jobs)["jobs"]
        failed = wait(jobs)
    except ClusterError as exc:
        print(f"[cluster] {exc}", file=sys.stderr)
        return 2
    for j in failed:
        logs = sorted(Path(j["script"]).parent.joinpath("logs").glob(f"{j['job']}_*.txt"))
        tail = logs[0].read_text(errors="replace")[-1500:] if logs else "(no log)"
        print(f"[cluster] job {j['job']} did not make {j['target']}; tail of its log:\n{tail}", file=sys.stderr)
    print(f"[cluster] {len(jobs) - len(failed)}/{len(jobs)} jobs made their target", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
