"""The campaign: every reference scene and study on one command, with Make's own graph.

    python -m workflow.campaign run --cores N --scenes ... --studies ...   (make campaign)
    python -m workflow.campaign study --name NAME --out FILE -- CMD ...     (a study's rule)
    python -m workflow.campaign gather --scenes ... --studies ... --out results/campaign/summary.json

``run`` works out the job budget (Make's ``-j`` times the most LIGGGHTS ranks of any scene
must not exceed the cores), runs ``make -j J campaign-graph`` (every scene's stage rules,
included together, so that Make runs independent stages of different scenes side by side
and a second call does only what is missing or out of date), and then gathers the
wall-clock of every stage into results/campaign/summary.json, printed as a table.
``SCHEDULER=slurm`` hands the same graph to SLURM instead (workflow/cluster.py).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from coupling.scene import SceneError, load_scene, read_json, write_json

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "workflow" / "scenes"
OUT = Path("results/campaign")


class CampaignError(Exception):
    pass


def scene_ranks(names: list[str]) -> dict[str, int]:
    """The LIGGGHTS ranks of each scene (``[dem] ranks``); a scene that runs no DEM stage counts 1."""
    ranks = {}
    for n in names:
        path = SCENES / f"{n}.toml"
        if not path.exists():
            raise CampaignError(f"campaign: scene {n!r} has no file {path}")
        try:
            sc = load_scene(path)
        except SceneError as exc:
            raise CampaignError(f"campaign: {exc}") from None
        dem = any(s in ("pack", "shear") for s in sc["scene"]["stages"])
        ranks[n] = int(sc["dem"]["ranks"]) if dem else 1
    return ranks


def budget(cores: int, ranks: dict[str, int]) -> int:
    """Make's -j for ``cores``: jobs x the widest stage's ranks <= cores."""
    if cores < 1:
        raise CampaignError(f"campaign: CORES={cores}: expected a whole number of cores >= 1")
    widest = max(ranks.values(), default=1)
    if widest > cores:
        name = max(ranks, key=ranks.get)
        raise CampaignError(f"campaign: workflow/scenes/{name}.toml: key dem.ranks = {widest} exceeds "
                            f"CORES={cores}; allowed: ranks <= CORES (raise CORES or lower the scene's ranks)")
    return max(1, cores // widest)


def cores_from(value: str) -> int:
    """CORES, or make's own -jN when CORES is empty, or the machine's cores."""
    if value.strip():
        try:
            return int(value)
        except ValueError:
            raise CampaignError(f"campaign: CORES={value!r}: expected a whole number of cores >= 1") from None
    for word in os.environ.get("MAKEFLAGS", "").split():
        if word.startswith("-j") and word[2:].isdigit():
            return int(word[2:])
    return os.cpu_count() or 1


# --- one study as a file target ---------------------------------------------------------
def study(name: str, out: Path, cmd: list[str]) -> int:
    """Run a study's command; on success write ``out`` with its wall-clock (a failed study
    leaves no file, so the next campaign runs it again; the study resumes its own runs).
    Under ``make -n`` it only prints the command, as a sub-make would.  Make's job-server
    descriptors are passed on, so the study's parallel runs stay inside Make's budget."""
    from workflow.jobserver import JobServer, dry_run
    if dry_run():
        print(" ".join(cmd))
        return 0
    server = JobServer()
    fds = tuple(fd for fd in (server.rfd, server.wfd) if fd is not None and server.state == "ok"
                and isinstance(fd, int))
    t0 = time.time()
    print(f"[campaign] study {name}: {' '.join(cmd)}", file=sys.stderr, flush=True)
    rc = subprocess.call(cmd, pass_fds=fds)
    if rc != 0:
        print(f"[campaign] study {name} FAILED (exit {rc}); no {out} written", file=sys.stderr)
        return rc
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, {"study": name, "wall_clock_s": round(time.time() - t0, 2),
                     "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "command": cmd})
    return 0


# --- the gathered summary ---------------------------------------------------------------
def gather(res: Path, scenes: list[str], studies: list[str], since: float | None = None) -> dict:
    """Every stage's wall-clock from the scenes' summary.json and the studies' records;
    ``ran`` says whether it ran after ``since`` (this campaign) or was already there."""
    stages, missing = [], []
    for n in scenes:
        s = res / n / "summary.json"
        if not s.exists():
            missing.append(n)
            continue
        wc = read_json(s).get("wall_clock_s", {})
        for st, sec in wc.items():
            if st == "total" or sec is None:
                continue
            base = st.split("_passes")[0].split("_verify")[0]
            stamp = res / n / f"{base}.json"
            ran = since is not None and stamp.exists() and stamp.stat().st_mtime >= since
            stages.append({"name": f"{n}/{st}", "wall_clock_s": float(sec), "ran": bool(ran)})
    for n in studies:
        s = res / "campaign" / "studies" / f"{n}.json"
        if not s.exists():
            missing.append(f"study:{n}")
            continue
        ran = since is not None and s.stat().st_mtime >= since
        stages.append({"name": f"study/{n}", "wall_clock_s": float(read_json(s)["wall_clock_s"]), "ran": bool(ran)})
    return {"stages": stages, "missing": missing,
            "stage_wall_clock_sum_s": round(sum(s["wall_clock_s"] for s in stages), 2)}


def table(summary: dict) -> str:
    rows = [f"{'stage':<44} {'wall-clock':>12}  "]
    for s in summary["stages"]:
        rows.append(f"{s['name']:<44} {s['wall_clock_s']:>10.1f} s  {'ran now' if s['ran'] else 'done before'}")
    rows.append(f"{'sum of stages':<44} {summary['stage_wall_clock_sum_s']:>10.1f} s")
    if "total_wall_clock_s" in summary:
        rows.append(f"{'campaign (this call, wall-clock)':<44} {summary['total_wall_clock_s']:>10.1f} s"
                    f"  on {summary['cores']} cores, make -j {summary['jobs']}")
    if summary["missing"]:
        rows.append("not done: " + " ".join(summary["missing"]))
    return "\n".join(rows)


def run(args) -> int:
    try:
        cores = cores_from(args.cores)
        ranks = scene_ranks(args.scenes)
        jobs = budget(cores, ranks)
    except CampaignError as exc:
        print(exc, file=sys.stderr)
        return 2
    res = Path(args.results)
    (res / "campaign").mkdir(parents=True, exist_ok=True)
    if args.scheduler == "slurm":
        from workflow import cluster
        try:
            jobs = cluster.submit(["campaign-graph"], ["CAMPAIGN=1"], res / "campaign" / "slurm",
                                  os.environ.get("GOUGE_LAUNCHER", "") or "mpirun")
        except cluster.ClusterError as exc:
            print(f"[campaign] {exc}", file=sys.stderr)
            return 2
        print(f"[campaign] {len(jobs)} SLURM jobs submitted ({res / 'campaign' / 'slurm' / 'jobs.json'}); "
              "`python -m workflow.cluster wait` waits for them, `make report` reads their results", file=sys.stderr)
        return 0
    print(f"[campaign] {len(args.scenes)} scenes, {len(args.studies)} studies; {cores} cores: "
          f"make -j {jobs} (widest scene {max(ranks.values())} LIGGGHTS rank(s))", file=sys.stderr, flush=True)
    t0 = time.time()
    cmd = [os.environ.get("MAKE", "make"), "--no-print-directory", "-j", str(jobs), "campaign-graph",
           f"CORES={cores}", "CAMPAIGN_SCENES=" + " ".join(args.scenes),
           "CAMPAIGN_STUDIES=" + " ".join(args.studies)] + (["-k"] if args.keep_going else [])
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    # stopped (end of a session, Ctrl-C): Make is stopped with its stages (LIGGGHTS resumes
    # from its restart files next time) and the summary still says what was done
    import signal
    proc = subprocess.Popen(cmd, env=env, start_new_session=True)

    def stop(signum, _frame):
        os.killpg(proc.pid, signal.SIGTERM)
    old = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}
    try:
        rc = proc.wait()
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    summary = gather(res, args.scenes, args.studies, since=t0)
    summary.update(total_wall_clock_s=round(time.time() - t0, 2), cores=cores, jobs=jobs,
                   complete=rc == 0 and not summary["missing"], make_exit=rc,
                   finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
    write_json(res / "campaign" / "summary.json", summary)
    print(table(summary))
    print(f"[campaign] {res / 'campaign' / 'summary.json'}" + ("" if rc == 0 else f" (make failed: exit {rc})"),
          file=sys.stderr)
    return rc


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--cores", default="")
    r.add_argument("--scenes", nargs="+", required=True)
    r.add_argument("--studies", nargs="*", default=[])
    r.add_argument("--results", default="results")
    r.add_argument("--scheduler", default="local", choices=("local", "slurm"))
    r.add_argument("--keep-going", action="store_true", help="make -k: run what does not depend on a failed stage")
    s = sub.add_parser("study")
    s.add_argument("--name", required=True)
    s.add_argument("--out", required=True, type=Path)
    s.add_argument("command", nargs=argparse.REMAINDER)
    g = sub.add_parser("gather")
    g.add_argument("--scenes", nargs="+", required=True)
    g.add_argument("--studies", nargs="*", default=[])
    g.add_argument("--results", default="results")
    g.add_argument("--out", required=True, type=Path)
    a = p.parse_args(argv)
    if a.cmd == "run":
        return run(a)
    if a.cmd == "study":
        cmd = a.command[1:] if a.command[:1] == ["--"] else a.command
        return study(a.name, a.out, cmd)
    summary = gather(Path(a.results), a.scenes, a.studies)
    write_json(a.out, summary)
    print(table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
