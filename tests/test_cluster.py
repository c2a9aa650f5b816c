"""The SLURM submission's reading of Make's graph and its batch scripts (no SLURM needed;
make test-cluster runs the real thing)."""
import textwrap

from workflow import cluster


def test_make_graph_and_job_order_follow_makes_database(tmp_path):
    (tmp_path / "Makefile").write_text(textwrap.dedent("""\
        .PHONY: all
        all: results/b/out results/c/out
        results/a/out: src.txt | orderonly
        \tmkdir -p $(@D) && cp $< $@
        results/b/out: results/a/out
        \tmkdir -p $(@D) && cp $< $@
        results/c/out: results/a/out results/b/out
        \tmkdir -p $(@D) && cat $^ > $@
        orderonly:
        \ttrue
        """))
    (tmp_path / "src.txt").write_text("x")
    (tmp_path / "orderonly").write_text("")
    graph, recipes = cluster.make_graph(["all"], [], root=tmp_path)
    assert graph["results/c/out"] == ["results/a/out", "results/b/out"]
    assert graph["results/a/out"] == ["src.txt"]                  # order-only prerequisites left out
    assert "all" in graph and "all" not in recipes and "src.txt" not in recipes
    order = cluster.job_targets(graph, recipes, ["all"])
    assert order == ["results/a/out", "results/b/out", "results/c/out"]
    assert all(cluster.out_of_date(t, [], root=tmp_path) for t in order)
    (tmp_path / "results" / "a").mkdir(parents=True)
    (tmp_path / "results" / "a" / "out").write_text("x")
    assert not cluster.out_of_date("results/a/out", [], root=tmp_path)
    assert cluster._upstream(graph, "results/c/out") >= {"results/a/out", "results/b/out", "src.txt"}


def test_a_stage_job_asks_for_its_scenes_ranks_and_waits_on_its_inputs(tmp_path):
    res = cluster.resources("results/demo_2ranks/shear/manifest.json")
    assert res["ntasks"] == 2 and res["stage"] == "shear" and res["scene"] == "demo_2ranks"
    assert cluster.resources("results/demo_2ranks/store.h5")["ntasks"] == 1
    assert cluster.resources("results/thermal_rock/rock/fem_V0.1.h5")["stage"] == "thermal_rock"
    st = cluster.resources("results/campaign/studies/numerics_dem.json")
    assert st["stage"] == "study:numerics_dem" and st["cpus"] == 2 and st["scene"] is None
    text = cluster.script("results/demo_2ranks/shear/manifest.json", res, ["11", "12"], ["CAMPAIGN=1"], tmp_path, "srun")
    assert "#SBATCH --ntasks=2" in text and "#SBATCH --dependency=afterok:11:12" in text
    assert text.rstrip().endswith("make --no-print-directory results/demo_2ranks/shear/manifest.json CAMPAIGN=1 "
                                  "SCENE=demo_2ranks LAUNCHER=srun")
    assert "#SBATCH --time=240" in text and "#SBATCH --mem=4000M" in text


def test_comparison_leaves_out_only_timings():
    s = {"wall_clock_s": {"a": 1}, "stage_elapsed_s": 3, "particle_steps_per_s": 5.0, "run_commit": "x",
         "substeps_per_sample": 8, "max_shear_rate_per_s": 1e6, "mu_steady": 0.4}
    assert set(cluster.comparable(s)) == {"substeps_per_sample", "max_shear_rate_per_s", "mu_steady"}
