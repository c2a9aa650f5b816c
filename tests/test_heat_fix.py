"""fix heat/friction (liggghts_ext/) against exact answers: two grains held in place, one
spinning, so that the contact slides (and rolls) at a known normal force and slip rate."""
import math
import os
from pathlib import Path
import subprocess

import numpy as np
import pytest

from conftest import ROOT
from coupling.liggghts import read_log

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "two_grains_sliding.in"
E, NU, R, GAP, DT = 7e10, 0.25, 0.5e-6, 0.96e-6, 5e-11

DATA = """two grains

2 atoms
2 atom types

-5e-6 5e-6 xlo xhi
-5e-6 5e-6 ylo yhi
-5e-7 5e-7 zlo zhi

Atoms

1 1 1e-6 3600 0 0 0
2 2 1e-6 3600 0 {gap!r} 0
"""


def run_pair(tmp_path, mu, mu_r, w, nsteps, heat="coulomb", deck=DECK, **extra):
    """The pair deck's series (and its atoms dump, when the deck writes one)."""
    (tmp_path / "two.data").write_text(DATA.format(gap=GAP))
    out = tmp_path / "out.txt"
    variables = {"datafile": tmp_path / "two.data", "mu": mu, "mu_r": mu_r, "w": w, "nsteps": nsteps,
                 "outfile": out, "heatmode": heat, **extra}
    cmd = [str(EXE), "-in", str(deck), "-log", str(tmp_path / "log"), "-screen", "none"]
    for k, v in variables.items():
        cmd += ["-var", k, repr(v) if isinstance(v, float) else str(v)]
    subprocess.run(cmd, check=True, cwd=tmp_path)
    series = np.loadtxt(out)
    atoms_file = Path(str(out) + ".atoms")
    return series, np.loadtxt(atoms_file, skiprows=9) if atoms_file.exists() else None


def hertz():
    """Normal force and tangential stiffness of LIGGGHTS' Hertz model for this pair."""
    delta = 2 * R - GAP
    e_star = E / (2 * (1 - NU ** 2))
    r_star = R / 2
    g_star = E / (2 * (1 + NU)) / (2 * (2 - NU))
    fn = 4 / 3 * e_star * math.sqrt(r_star) * delta ** 1.5
    kt = 8 * g_star * math.sqrt(r_star * delta)
    return fn, kt, delta


@pytest.mark.parametrize("mu, w", [(0.8, 1e6), (0.3, 4e5)])
def test_sliding_heat_is_mu_fn_v_t(tmp_path, mu, w):
    fn, kt, delta = hertz()
    v = w * (R - delta / 2)                       # slip rate of the spinning surface
    nsteps = 4000
    series, atoms = run_pair(tmp_path, mu, 0.0, w, nsteps)
    # the tangential spring grows by v dt a step until it reaches mu Fn: onset step known
    onset = math.floor(mu * fn / (kt * v * DT)) + 1
    sliding = series[:, 2] > 0
    assert series[sliding, 0][0] == onset
    assert sliding[series[:, 0] >= onset].all()
    expected = mu * fn * v * DT * (nsteps - onset + 1)
    assert series[-1, 1] == pytest.approx(expected, rel=1e-9, abs=0)
    assert series[-1, 4] == 0.0                    # no rolling resistance, no rolling heat
    # half to each grain
    assert atoms[0, 2] == pytest.approx(expected / 2, rel=1e-9, abs=0)
    assert atoms[1, 2] == pytest.approx(expected / 2, rel=1e-9, abs=0)


def test_frictionless_pair_gives_no_coulomb_heat(tmp_path):
    """A type pair of friction 0 (melt with anything): no tangential force, no limit, no Eq. 1
    heat, though the other entries of the table have friction."""
    series, atoms = run_pair(tmp_path, 0.0, 0.0, 1e6, 500)
    assert (series[:, 1] == 0.0).all() and (series[:, 2] == 0.0).all()
    assert (atoms[:, 2] == 0.0).all()


def test_rolling_resistance_heat_at_its_limit(tmp_path):
    fn, kt, delta = hertz()
    mu, mu_r, w, nsteps = 0.8, 0.3, 1e6, 4000
    r_eff = R / 2
    series, atoms = run_pair(tmp_path, mu, mu_r, w, nsteps)
    # rolling spring k_r = kt r_eff^2 grows by k_r w dt a step up to mu_r r_eff Fn
    onset = math.floor(mu_r * fn / (kt * r_eff * w * DT)) + 1
    expected_roll = mu_r * r_eff * fn * w * DT * (nsteps - onset + 1)
    assert series[-1, 4] == pytest.approx(expected_roll, rel=1e-6, abs=0)
    v = w * (R - delta / 2)
    slide_onset = math.floor(mu * fn / (kt * v * DT)) + 1
    assert series[-1, 3] == pytest.approx(mu * fn * v * DT * (nsteps - slide_onset + 1), rel=1e-9, abs=0)
    assert atoms[:, 2].sum() == pytest.approx(series[-1, 1], rel=1e-12, abs=0)


def test_heat_all_is_eq1_plus_the_stored_spring_energy(tmp_path):
    """'heat all' counts the work given to the contact less the normal elastic energy: with the
    grains held, that is the sliding and rolling heat plus what the tangential and rolling
    springs hold at their limits, (mu Fn)^2 / 2 kt and (mu_r R* Fn)^2 / 2 k_r."""
    fn, kt, delta = hertz()
    mu, mu_r, w, nsteps = 0.8, 0.3, 1e6, 4000
    r_eff = R / 2
    series, atoms = run_pair(tmp_path, mu, mu_r, w, nsteps, heat="all")
    stored = (mu * fn) ** 2 / (2 * kt) + (mu_r * r_eff * fn) ** 2 / (2 * kt * r_eff ** 2)
    q_all, q_eq1 = series[-1, 5], series[-1, 3] + series[-1, 4]
    # the springs grow by one increment a step: the discrete sum exceeds the integral by about
    # one increment over the number of loading steps (~ 1 / onset, here < 1 %)
    onset = min(mu * fn / (kt * w * (R - delta / 2) * DT), mu_r * fn / (kt * r_eff * w * DT))
    assert q_all - q_eq1 == pytest.approx(stored, rel=2.0 / onset, abs=0)
    assert series[-1, 1] == q_all                  # the heat given is the 'all' total
    assert atoms[:, 2].sum() == pytest.approx(q_all, rel=1e-12, abs=0)
    assert atoms[0, 2] == pytest.approx(atoms[1, 2], rel=1e-12, abs=0)


DECKS = ROOT / "tests" / "decks"
COLLISION = DECKS / "two_grains_collision.in"


def run_collision(tmp_path, e_n, mu, mu_r, vx, vy, w, nsteps=4000, ranks=1, dt=DT):
    (tmp_path / "two.data").write_text(DATA.format(gap=1.3e-6).replace("1 1 1e-6 3600 0 0 0",
                                                                      "1 1 1e-6 3600 -0.6e-6 0 0"))
    out = tmp_path / "out.txt"
    cmd = [str(EXE), "-in", str(COLLISION), "-log", str(tmp_path / "log"), "-screen", "none",
           "-var", "decks", str(DECKS), "-var", "datafile", str(tmp_path / "two.data"), "-var", "e_n", str(e_n), "-var", "mu", str(mu),
           "-var", "mu_r", str(mu_r), "-var", "vx", str(vx), "-var", "vy", str(vy), "-var", "w", str(w),
           "-var", "nsteps", str(nsteps), "-var", "outfile", str(out), "-var", "dt", repr(dt)]
    if ranks > 1:
        from coupling.liggghts import clean_env, mpirun_prefix
        cmd = mpirun_prefix(ranks) + cmd
        subprocess.run(cmd, check=True, cwd=tmp_path, env=clean_env())
    else:
        subprocess.run(cmd, check=True, cwd=tmp_path)
    return np.loadtxt(out), np.loadtxt(str(out) + ".atoms", skiprows=9)


@pytest.mark.parametrize("e_n, mu, mu_r, w", [(0.5, 0.0, 0.0, 0.0), (0.9, 0.8, 0.3, 2e6), (0.99, 0.3, 0.0, -1e6)])
def test_collision_heat_all_is_the_kinetic_energy_lost(tmp_path, e_n, mu, mu_r, w):
    """Two free grains collide (obliquely, one spinning): after they separate nothing is
    stored, so every dissipation counted must be the kinetic energy (with rotation) lost."""
    series, atoms = run_collision(tmp_path, e_n, mu, mu_r, vx=0.0, vy=20.0, w=w)
    k0, k1 = series[0, 6], series[-1, 6]
    assert series[-1, 5] > 0.0 and k1 < k0
    # the contact is over: the last rows no longer change
    assert series[-1, 5] == series[-20, 5]
    lost = k0 - k1
    # the work of the contact forces at full-step velocities sums to velocity Verlet's kinetic
    # energy change but for end terms: to round-off once the contact is over
    assert series[-1, 7] == pytest.approx(lost, rel=1e-10, abs=0)
    # less the normal elastic energy, integrated as f_el d(delta): second order in dt,
    # a few 1e-9 here (test_heat_all_converges_in_dt)
    assert series[-1, 5] == pytest.approx(lost, rel=1e-7, abs=0)
    assert series[-1, 1] == series[-1, 5]
    if mu == 0.0:
        # frictionless, head-on: all of it is the normal damping, none is sliding
        assert series[-1, 4] == pytest.approx(lost, rel=1e-7, abs=0)
        assert series[-1, 2] == 0.0
    assert atoms[:, 2].sum() == pytest.approx(series[-1, 5], rel=1e-12, abs=0)


def read_steps(path):
    """A LIGGGHTS dump of every step (2 atoms): {step: rows sorted by id}."""
    lines = Path(path).read_text().splitlines()
    steps, k = {}, 0
    while k < len(lines):
        step = int(lines[k + 1])
        n = int(lines[k + 3])
        steps[step] = np.array([[float(x) for x in row.split()] for row in lines[k + 9:k + 9 + n]])
        k += 9 + n
    return steps


def run_collision_steps(tmp_path, mu, mu_r, w, heat="coulomb", nsteps=3000):
    """Two free grains colliding obliquely, grain 1 spinning at w (two_grains_collision_steps.in):
    the fix's series and every step's dumped state ({step: rows sorted by id})."""
    (tmp_path / "two.data").write_text(DATA.format(gap=1.3e-6).replace("1 1 1e-6 3600 0 0 0",
                                                                      "1 1 1e-6 3600 -0.6e-6 0 0"))
    out = tmp_path / "out.txt"
    subprocess.run([str(EXE), "-in", str(DECKS / "two_grains_collision_steps.in"), "-log", str(tmp_path / "log"),
                    "-screen", "none", "-var", "decks", str(DECKS), "-var", "datafile", str(tmp_path / "two.data"),
                    "-var", "e_n", "0.9", "-var", "mu", str(mu), "-var", "mu_r", str(mu_r), "-var", "vx", "0.0",
                    "-var", "vy", "20.0", "-var", "w", str(w), "-var", "nsteps", str(nsteps), "-var", "outfile", str(out),
                    "-var", "heatmode", heat], check=True, cwd=tmp_path)
    return np.loadtxt(out), read_steps(str(out) + ".steps")


@pytest.mark.parametrize("mu, mu_r, w", [(0.8, 0.3, 2e6), (0.3, 0.0, -1e6)])
def test_sliding_and_rolling_heat_of_free_grains_at_full_step_velocities(tmp_path, mu, mu_r, w):
    """Eq. 1 and the rolling heat of two free colliding grains, recomputed step by step from
    the dumped state after the step (positions, full-step velocities and spins, the contact's
    force and torque on grain 1): mu |F_n| |v_t| dt at the steps where |F_t| = mu |F_n|, and
    mu_r R* |F_n| |w_1 - w_2| dt where the rolling torque is at its limit.  The fix takes
    these at v(n+1/2) in the pair loop and adds the second half kick's change per atom."""
    series, steps = run_collision_steps(tmp_path, mu, mu_r, w)
    slide = roll = 0.0
    n_slide = n_roll = 0
    for step in range(1, 3001):
        a, b = steps[step]
        # columns: id x y vx vy omegaz fx fy tqz radius
        d = a[1:3] - b[1:3]
        r = math.hypot(*d)
        delta = a[9] + b[9] - r
        if delta <= 0.0:
            continue
        en = d / r
        F = a[6:8]
        fn = F @ en
        ft = F - fn * en
        cri, crj = a[9] - 0.5 * delta, b[9] - 0.5 * delta
        vr = a[3:5] - b[3:5]
        vt = vr - (vr @ en) * en - (cri * a[5] + crj * b[5]) * np.array([-en[1], en[0]])
        limit = mu * abs(fn)
        if limit > 0 and abs(math.hypot(*ft) / limit - 1.0) <= 1e-9:
            slide += limit * math.hypot(*vt) * DT
            n_slide += 1
        rlimit = mu_r * a[9] * b[9] / (a[9] + b[9]) * abs(fn)
        mr = a[8] + cri * (en[0] * ft[1] - en[1] * ft[0])
        if rlimit > 0 and abs(abs(mr) / rlimit - 1.0) <= 1e-6:
            roll += rlimit * abs(a[5] - b[5]) * DT
            n_roll += 1
    assert n_slide > 100 and series[-1, 2] > 0.0
    assert series[-1, 2] == pytest.approx(slide, rel=1e-9, abs=0)
    if mu_r > 0.0:
        assert n_roll > 50
        assert series[-1, 3] == pytest.approx(roll, rel=1e-9, abs=0)
    else:
        assert series[-1, 3] == 0.0
    assert series[-1, 1] == pytest.approx(slide + roll, rel=1e-9, abs=0)


@pytest.mark.parametrize("heat", ["coulomb", "all"])
def test_each_grains_heat_adds_up_to_the_fixs_total_at_every_step(tmp_path, heat):
    """The heat the two colliding grains hold (per-atom frictionHeat: each its half of the
    contact's heat at v(n+1/2) and its own side of the second half kick's change, the
    Coulomb and rolling terms among them) adds up to the fix's total at every step: the
    per-atom and the total paths of the fix are the same heat.  (Sums of up to 6000 terms in
    two orders: rel 1e-11.)"""
    series, steps = run_collision_steps(tmp_path, 0.8, 0.3, 2e6, heat=heat)
    assert series[-1, 2] > 0.0 and series[-1, 3] > 0.0          # it slid and rolled
    for row in series:
        a, b = steps[int(row[0])]
        assert a[10] + b[10] == pytest.approx(row[1], rel=1e-11, abs=1e-300)
    assert series[-1, 1] > 0.0


def test_heat_all_converges_in_dt(tmp_path):
    """The one approximation of 'heat all' is the normal elastic energy integrated step by
    step: its error is second order, so halving the step divides it by about 4."""
    errors = []
    for k, dt in enumerate((DT, DT / 2)):
        (tmp_path / str(k)).mkdir()
        series, _ = run_collision(tmp_path / str(k), 0.5, 0.0, 0.0, 0.0, 20.0, 0.0, nsteps=4000 * 2 ** k, dt=dt)
        errors.append(abs(series[-1, 5] / (series[0, 6] - series[-1, 6]) - 1.0))
    assert errors[1] > 0.0
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_collision_heat_serial_and_two_ranks_agree(tmp_path):
    """The grains on two ranks (ghost partners, velocities sent at the end of the step): the
    same totals as in serial to round-off."""
    runs = []
    for ranks in (1, 2):
        (tmp_path / str(ranks)).mkdir()
        series, atoms = run_collision(tmp_path / str(ranks), 0.9, 0.8, 0.3, 0.0, 20.0, 2e6, ranks=ranks)
        runs.append((series[-1], atoms))
        assert f"on {ranks} procs" in read_log(tmp_path / str(ranks) / "log")
    assert np.allclose(runs[0][0][1:], runs[1][0][1:], rtol=1e-10, atol=0)
    assert np.allclose(runs[0][1][:, 2], runs[1][1][:, 2], rtol=1e-10, atol=0)


def run_mechanics(tmp_path, exe, withfix, nsteps=1500):
    """The colliding pair stopped in mid-contact: positions, velocities, forces, torques."""
    (tmp_path / "two.data").write_text(DATA.format(gap=1.3e-6).replace("1 1 1e-6 3600 0 0 0",
                                                                      "1 1 1e-6 3600 -0.6e-6 0 0"))
    out = tmp_path / "state.txt"
    subprocess.run([str(exe), "-in", str(DECKS / "two_grains_mechanics.in"), "-log", str(tmp_path / "log"),
                    "-screen", "none", "-var", "decks", str(DECKS), "-var", "datafile", str(tmp_path / "two.data"),
                    "-var", "e_n", "0.9", "-var", "mu", "0.8", "-var", "mu_r", "0.3", "-var", "vx", "0.0",
                    "-var", "vy", "20.0", "-var", "w", "2e6", "-var", "nsteps", str(nsteps),
                    "-var", "outfile", str(out), "-var", "withfix", str(withfix)], check=True, cwd=tmp_path)
    return out.read_text().splitlines()[9:]


def test_trajectory_is_debian_liggghts_bit_for_bit(tmp_path):
    """The project's compiled pair variant and the heat fix change nothing in the mechanics:
    the same digits as Debian's liggghts (its generic contact model), in mid-contact."""
    import shutil
    debian = shutil.which("liggghts")
    assert debian is not None
    runs = {}
    for name, exe, withfix in (("debian", debian, 0), ("project", EXE, 0), ("project_fix", EXE, 1)):
        (tmp_path / name).mkdir()
        runs[name] = run_mechanics(tmp_path / name, exe, withfix)
    assert "heat/friction" in read_log(tmp_path / "project_fix" / "log")
    forces = np.array([[float(v) for v in row.split()[6:]] for row in runs["debian"]])
    assert np.abs(forces).max() > 0.0            # stopped while the grains touch
    assert runs["project"] == runs["debian"]
    assert runs["project_fix"] == runs["debian"]


def test_heat_fix_refuses_a_pair_style_it_is_not_compiled_into(tmp_path):
    """With another contact model the pair loop would never hand contacts to the fix: the run
    stops at once, naming the combination allowed."""
    deck = tmp_path / "hooke.in"
    deck.write_text(DECK.read_text().replace("tangential history", "tangential no_history"))
    (tmp_path / "two.data").write_text(DATA.format(gap=GAP))
    r = subprocess.run([str(EXE), "-in", str(deck), "-log", str(tmp_path / "log"), "-screen", "none",
                        "-var", "datafile", str(tmp_path / "two.data"), "-var", "mu", "0.5", "-var", "mu_r", "0.1",
                        "-var", "w", "1e6", "-var", "nsteps", "10", "-var", "outfile", str(tmp_path / "out.txt"),
                        "-var", "heatmode", "all"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode != 0
    log = read_log(tmp_path / "log")
    assert "not one the project compiles" in log and "model hertz, tangential history" in log


def test_a_grain_heated_at_a_known_rate_melts_when_the_enthalpy_method_says(tmp_path):
    """melt_at T_m L (enthalpy method): each grain of the sliding pair takes mu Fn v dt / 2 a
    step from the onset of sliding; it reaches T_m after m c_p (T_m - T0) of it, then its melt
    fraction grows by that heat / (m L) a step until 1: the steps are known exactly."""
    fn, kt, delta = hertz()
    mu, w, nsteps = 0.8, 1e6, 4000
    v = w * (R - delta / 2)
    onset = math.floor(mu * fn / (kt * v * DT)) + 1
    h = 0.5 * mu * fn * v * DT                    # heat per grain and step once sliding
    m = 3600 * math.pi * R ** 2                   # LIGGGHTS' 2D disc of unit depth
    cp, t0 = 1e-3, 300.0                          # (a small c_p: T_m - T0 of 0.7 K keeps its digits)
    tm = t0 + 1000 * h / (m * cp)                 # reached after 1000 sliding steps
    latent = 1500 * h / m                         # taken over 1500 more
    s, _ = run_pair(tmp_path, mu, 0.0, w, nsteps, deck=ROOT / "tests" / "decks" / "two_grains_melting.in",
                    cp=cp, t0=t0, tm=tm, latent=latent)
    step, f1, f2 = s[:, 0], s[:, 2], s[:, 3]
    expected = np.clip((step - onset + 1 - 1000) / 1500.0, 0.0, 1.0)
    assert np.abs(f1 - expected).max() < 1e-9 and np.abs(f2 - expected).max() < 1e-9
    assert step[f1 > 0][0] == onset + 1000         # the first step past T_m
    assert step[f1 >= 1.0 - 1e-9][0] == onset - 1 + 2500      # molten: 1500 steps of latent heat later


@pytest.mark.parametrize("feature", ["dry", "inrun"])
def test_force_sums_read_from_atom_f_are_the_sums_the_hook_kept(tmp_path, monkeypatch, feature):
    """In a step without melt the hook keeps the contact force and torque sums only for the
    atoms other fixes act on (the walls); end_of_step reads the others' from atom->f and
    atom->torque.  GOUGE_HEAT_KEEP_SUMS makes it keep every atom's, as before: the canonical
    runs of workflow.stamp (wall series, the last grain and contact dumps, every digit
    printed) are the same either way."""
    from workflow.stamp import behaviour
    monkeypatch.delenv("GOUGE_HEAT_KEEP_SUMS", raising=False)
    read = behaviour(feature, EXE, tmp_path / "read")
    monkeypatch.setenv("GOUGE_HEAT_KEEP_SUMS", "1")
    kept = behaviour(feature, EXE, tmp_path / "kept")
    assert read == kept
