"""coupling.liggghts: a run reads copies of the decks in its own work folder."""
from coupling import liggghts


def test_deck_copies_fresh_unless_resumed(tmp_path):
    folder = liggghts.deck_copies(tmp_path, "shear.in")
    for name in ("shear.in", "common.in"):
        assert (folder / name).read_text() == (liggghts.DECKS / name).read_text()
    (folder / "shear.in").write_text("# the deck this run started with\n")
    kept = liggghts.deck_copies(tmp_path, "shear.in", keep=True)        # a resumed run
    assert (kept / "shear.in").read_text() == "# the deck this run started with\n"
    again = liggghts.deck_copies(tmp_path, "shear.in")                   # a new run in the same folder
    assert (again / "shear.in").read_text() == (liggghts.DECKS / "shear.in").read_text()
    assert not list(folder.glob("*.tmp"))


def test_command_reads_the_copies_with_absolute_paths(tmp_path, monkeypatch):
    from pathlib import Path
    monkeypatch.setattr(liggghts, "liggghts_binary", lambda project=False: "liggghts")
    monkeypatch.chdir(tmp_path)
    folder = liggghts.deck_copies(tmp_path / "work", "pack.in")
    cmd = liggghts.command("pack.in", {"datafile": Path("rel/init.data"), "dt": 5e-11}, tmp_path / "log",
                           decks=folder)
    assert cmd[cmd.index("-in") + 1] == str(folder / "pack.in")
    assert cmd[cmd.index("common") + 1] == str(folder / "common.in")
    assert cmd[cmd.index("datafile") + 1] == str(tmp_path / "rel" / "init.data")
    assert cmd[cmd.index("dt") + 1] == "5.0000000000000002e-11"


def test_logs_with_liggghts_garbage_bytes_are_read(tmp_path):
    """LIGGGHTS-PUBLIC 3.8 may print freed memory after an ERROR line (its "tip of the day"
    is a dangling c_str()): the log reader and the failure tail must still show the error."""
    log = tmp_path / "log"
    log.write_bytes(b"ERROR: fix heat/friction: allowed: hertz (fix_heat_friction.cpp:174)\n"
                    b" p\xce\xf9\x06\xb5U (fix_heat_friction.cpp:174)\n")
    assert "ERROR: fix heat/friction" in liggghts.read_log(log)
    assert "ERROR: fix heat/friction" in liggghts.tail(log, 5)


def test_failure_headline_names_the_error_and_what_it_means(tmp_path):
    """A failed LIGGGHTS run's first ERROR line (from the log or the screen output) heads the
    stage's message, with what it means in this project's runs."""
    out = tmp_path / "shear.stdout"
    out.write_text("Step Atoms KinEng\n0 333 2.7e-11\nERROR: Lost atoms: original 333 current 331 (thermo.cpp:445)\n")
    head = liggghts.explain("run 1429 upto\n", out)
    assert head.startswith(": ERROR: Lost atoms: original 333 current 331")
    assert "grains left the simulation box" in head and "dem.timestep_s" in head
    assert liggghts.explain("ERROR: Illegal fix command (fix.cpp:1)\n", tmp_path / "none") == \
        ": ERROR: Illegal fix command (fix.cpp:1)"
    assert liggghts.explain("all fine\n", out.with_name("missing")) == ""


def test_a_run_s_clock_keeps_each_invocation_s_time(tmp_path, monkeypatch):
    """RunClock: every invocation of run() adds its time to the run's clock file, updated as
    it goes (a killed invocation keeps what it had spent) and kept when it fails."""
    import pytest
    monkeypatch.setattr(liggghts, "prepared_command", lambda *a, **k: ["sleep", "1.2"])
    clock = liggghts.RunClock(tmp_path / "clock.json")
    assert clock.entries() == [] and clock.total_s() == 0
    seen = []
    real_set = liggghts.RunClock.set
    monkeypatch.setattr(liggghts.RunClock, "set", lambda self, i, s: (seen.append(s), real_set(self, i, s)))
    wall = liggghts.run("shear.in", {}, tmp_path / "log", clock=clock, every_s=0.5)
    assert len(clock.entries()) == 1 and clock.entries()[0] == pytest.approx(wall, abs=1e-3) and wall >= 1.2
    assert len(seen) >= 2 and 0.5 <= seen[0] < wall              # updated while it ran, then at its end
    monkeypatch.setattr(liggghts, "prepared_command", lambda *a, **k: ["sh", "-c", "sleep 0.3; exit 3"])
    with pytest.raises(liggghts.LiggghtsError):
        liggghts.run("shear.in", {}, tmp_path / "log", clock=clock)
    e = clock.entries()
    assert len(e) == 2 and e[0] == pytest.approx(wall, abs=1e-3) and e[1] >= 0.3
    assert clock.total_s() == pytest.approx(sum(e))
    (tmp_path / "clock.json").write_text("{}")
    with pytest.raises(liggghts.LiggghtsError, match="clock.json: not a run clock"):
        clock.total_s()
