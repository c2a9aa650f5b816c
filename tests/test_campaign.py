"""The campaign's machinery: Make's job server seen from a study, the job budget, a study's
record, the gathered wall-clocks.  Real GNU Make runs the job-server cases."""
import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

from conftest import ROOT
from workflow import campaign
from workflow.jobserver import JobServer, dry_run

PY = sys.executable


def _make(tmp_path, makefile: str, *args) -> subprocess.CompletedProcess:
    (tmp_path / "Makefile").write_text(textwrap.dedent(makefile))
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.run(["make", "--no-print-directory", "-C", str(tmp_path), *args], env=env,
                          capture_output=True, text=True, timeout=120)


SWEEP = """\
    import sys, time
    from pathlib import Path
    from workflow.jobs import run_parallel
    base = Path(sys.argv[1]); n = int(sys.argv[2])
    jobs = []
    for i in range(n):
        d = base / f"run{i}"; d.mkdir(parents=True, exist_ok=True)
        # each run records its start and end, then sleeps: overlap = concurrency
        cmd = [sys.executable, "-c", "import time,sys; p=sys.argv[1]; open(p+'/t','w').write(str(time.time())+' ');"
               "time.sleep(3); open(p+'/t','a').write(str(time.time()))", str(d)]
        jobs.append((f"run{i}", d, cmd))
    run_parallel(jobs, 4, lambda d: False, "sweep")
"""


def _max_overlap(folders) -> int:
    spans = [tuple(map(float, (f / "t").read_text().split())) for f in folders]
    return max(sum(1 for a, b in spans if a <= t < b) for t, _ in spans)


@pytest.mark.slow
def test_a_study_takes_its_extra_runs_from_makes_job_server(tmp_path):
    """Under make -j 2 with one other job busy all along (30 s, the sweep needs about 20), a
    sweep allowed 4 runs at once runs them one at a time (its implicit slot only); under
    make -j 3 alone, three at once; without -j, its own limit (4)."""
    (tmp_path / "sweep.py").write_text(textwrap.dedent(SWEEP))
    mk = f"""\
    .PHONY: all sweep busy alone
    all: sweep busy
    sweep:
    \t+{PY} sweep.py runs 4
    busy:
    \tsleep 30
    alone:
    \t+{PY} sweep.py alone 4
    """
    r = _make(tmp_path, mk, "-j", "2", "all")
    assert r.returncode == 0, r.stderr
    assert _max_overlap([tmp_path / "runs" / f"run{i}" for i in range(4)]) == 1
    r = _make(tmp_path, mk, "-j", "3", "alone")
    assert r.returncode == 0, r.stderr
    assert _max_overlap([tmp_path / "alone" / f"run{i}" for i in range(4)]) == 3
    r = _make(tmp_path, mk.replace("alone 4", "free 4"), "alone")
    assert r.returncode == 0, r.stderr
    assert _max_overlap([tmp_path / "free" / f"run{i}" for i in range(4)]) == 4


def test_job_server_states_and_tokens_go_back():
    assert JobServer("").state == "none"
    assert JobServer(" -j2 --jobserver-auth=97,98").state == "closed"     # descriptors not passed
    r, w = os.pipe()
    os.set_blocking(r, False)
    os.write(w, b"++")
    js = JobServer(f" -j3 --jobserver-auth={r},{w}")
    assert js.state == "ok"
    assert js.try_acquire() and js.try_acquire() and not js.try_acquire()
    js.release_all()
    assert os.read(r, 10) == b"++"
    os.close(r), os.close(w)


def test_dry_run_reads_makes_flags():
    assert dry_run("n -j2 --jobserver-auth=3,4") and dry_run("kn")
    assert not dry_run("k -j2") and not dry_run(" -j2 --no-print-directory") and not dry_run("")


def test_budget_keeps_jobs_times_ranks_within_the_cores():
    assert campaign.budget(2, {"a": 1, "b": 1}) == 2
    assert campaign.budget(4, {"a": 2, "b": 1}) == 2
    assert campaign.budget(5, {"a": 2}) == 2
    with pytest.raises(campaign.CampaignError, match=r"dem.ranks = 4 exceeds CORES=2"):
        campaign.budget(2, {"a": 4})
    with pytest.raises(campaign.CampaignError, match="CORES=0"):
        campaign.budget(0, {"a": 1})
    with pytest.raises(campaign.CampaignError, match="'two'"):
        campaign.cores_from("two")


def test_the_reference_scenes_fit_two_cores():
    ranks = campaign.scene_ranks(["dry_H45", "thermal_rock", "melt_phi30"])
    assert ranks["thermal_rock"] == 1 and campaign.budget(2, ranks) == 2


def test_a_study_leaves_a_record_only_when_it_succeeds(tmp_path, monkeypatch):
    monkeypatch.setenv("MAKEFLAGS", "")
    out = tmp_path / "s" / "ok.json"
    assert campaign.study("ok", out, [PY, "-c", "pass"]) == 0
    assert json.loads(out.read_text())["wall_clock_s"] >= 0
    bad = tmp_path / "s" / "bad.json"
    assert campaign.study("bad", bad, [PY, "-c", "raise SystemExit(3)"]) == 3
    assert not bad.exists()
    monkeypatch.setenv("MAKEFLAGS", "n")                  # make -n: printed, not run
    marker = tmp_path / "ran"
    assert campaign.study("dry", tmp_path / "dry.json", [PY, "-c", f"open({str(marker)!r}, 'w')"]) == 0
    assert not marker.exists() and not (tmp_path / "dry.json").exists()


def test_gather_lists_every_stage_and_what_is_missing(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "summary.json").write_text(json.dumps({"wall_clock_s": {"pack": 1.5, "shear": 10.0, "total": 11.5}}))
    (tmp_path / "a" / "shear.json").write_text("{}")
    (tmp_path / "campaign" / "studies").mkdir(parents=True)
    (tmp_path / "campaign" / "studies" / "melt.json").write_text(json.dumps({"wall_clock_s": 3.0}))
    old = time.time() - 100
    os.utime(tmp_path / "campaign" / "studies" / "melt.json", (old, old))
    g = campaign.gather(tmp_path, ["a", "b"], ["melt", "extreme"], since=time.time() - 10)
    names = {s["name"]: s for s in g["stages"]}
    assert set(names) == {"a/pack", "a/shear", "study/melt"}
    assert names["a/shear"]["ran"] and not names["a/pack"]["ran"] and not names["study/melt"]["ran"]
    assert g["stage_wall_clock_sum_s"] == 14.5
    assert g["missing"] == ["b", "study:extreme"]
