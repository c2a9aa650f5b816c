"""Energy audit arithmetic on hand-built series with known answers."""
import numpy as np
import pytest

from coupling import energy as en


def test_cumulative_wall_work_of_block_means():
    step = np.array([200, 400, 600])
    p = np.array([1.0, 2.0, 4.0])                  # mean power of each 200-step block
    assert np.allclose(en.cumulative_wall_work(step, p, 1e-3), [0.2, 0.6, 1.4])


def test_audit_exact_when_all_work_is_heat():
    step = np.arange(1, 11) * 100
    p = np.full(10, 3.0)
    ww = en.cumulative_wall_work(step, p, 1e-6)
    ke = np.linspace(1e-6, 2e-6, 10)
    wall = {"step": step, "P_wall_mean_W": p, "ke_grains_J": ke, "erot_grains_J": np.zeros(10),
            "W_slide_J": 0.25 * (ww - ke), "W_roll_J": 0.75 * (ww - ke), "W_contacts_J": ww - ke}
    rows = step >= 300
    a = en.audit(wall, 1e-6, rows)
    assert a["rel_error"] == pytest.approx(0.0, abs=1e-12)
    assert a["W_wall_J"] == pytest.approx(3.0 * 700 * 1e-6, rel=1e-12, abs=0)
    assert a["W_slide_J"] == pytest.approx(0.25 * a["Q_J"], rel=1e-12, abs=0)
    # 10 % of the available work not turned into heat -> -0.1
    wall["W_roll_J"] = 0.65 * (ww - ke)
    assert en.audit(wall, 1e-6, rows)["rel_error"] == pytest.approx(-0.1, rel=1e-12, abs=0)


def test_audit_of_every_dissipation():
    """'all' heat: Q is W_dissipated; the Coulomb part's error and the shares stay reported."""
    step = np.arange(1, 11) * 100
    p = np.full(10, 3.0)
    ww = en.cumulative_wall_work(step, p, 1e-6)
    ke = np.linspace(1e-6, 2e-6, 10)
    avail = ww - ke
    wall = {"step": step, "P_wall_mean_W": p, "ke_grains_J": ke, "erot_grains_J": np.zeros(10),
            "W_slide_J": 0.5 * avail, "W_roll_J": 0.3 * avail, "W_contacts_J": avail,
            "W_damp_J": 0.15 * avail, "W_dissipated_J": 0.99 * avail}
    rows = step >= 300
    a = en.audit(wall, 1e-6, rows, heat="all")
    assert a["rel_error"] == pytest.approx(-0.01, rel=1e-9, abs=0)
    assert a["rel_error_coulomb"] == pytest.approx(-0.2, rel=1e-9, abs=0)
    assert a["coulomb_share"] == pytest.approx(0.8, rel=1e-9, abs=0)
    assert a["W_other_J"] == pytest.approx(0.04 * (avail[-1] - avail[2]), rel=1e-9, abs=0)
    assert en.audit(wall, 1e-6, rows)["rel_error"] == pytest.approx(-0.2, rel=1e-9, abs=0)
    del wall["W_dissipated_J"]
    with pytest.raises(ValueError, match="W_dissipated_J"):
        en.audit(wall, 1e-6, rows, heat="all")


def test_hertz_elastic_energy_and_adiabatic_temperature():
    assert en.hertz_elastic_energy(np.array([2.0, 1.0]), np.array([0.5, 1.0])) == pytest.approx(0.4 * 2.0, rel=1e-12, abs=0)
    assert en.adiabatic_temperature(np.array([1074.0]), np.array([1.0]), 1074.0)[0] == pytest.approx(301.0, rel=1e-12, abs=0)


def _series():
    """Ten rows of a run whose every term is known: rows at steps 100 ... 1000 (fix print
    writes no row at step 0), power 3 W, dt 1e-6 s."""
    step = np.arange(1, 11) * 100
    p = np.full(10, 3.0)
    ww = 3.0 * step * 1e-6                           # exact: the first block starts at step 0
    ke = np.linspace(1e-6, 2e-6, 10)
    return step, p, ww, ke


def test_grain_heat_is_decided_in_one_place():
    step, p, ww, ke = _series()
    wall = {"step": step, "W_slide_J": np.full(10, 1.0), "W_roll_J": np.full(10, 2.0),
            "W_dissipated_J": np.full(10, 4.0)}
    assert np.array_equal(en.grain_heat(wall, "coulomb"), np.full(10, 3.0))
    assert np.array_equal(en.grain_heat(wall, "all"), np.full(10, 4.0))
    assert en.heat_sources_of_run("all", wall) == "all"
    with pytest.raises(ValueError, match="expected 'all' or 'coulomb'"):
        en.grain_heat(wall, "some")
    wall["W_dissipated_J"] = np.full(10, np.nan)     # a run of the first version
    assert en.heat_sources_of_run("all", wall) == "coulomb"
    with pytest.raises(ValueError, match="W_dissipated_J"):
        en.grain_heat(wall, "all")


def test_whole_run_audit_starts_at_step_0_and_counts_the_elastic_energy():
    """From step 0 (no heat, no kinetic energy, no wall work) to the last row: the wall's
    work 3 W x 1000 steps x 1e-6 s, the final kinetic energy and the change of elastic
    energy between the first and last contact samples all enter; the heat that closes the
    balance gives a zero error (round-off), and a heat 1 % short gives -0.01."""
    step, p, ww, ke = _series()
    e0, e1 = 2e-5, 5e-5                               # Hertz energy at step 0 and at the end
    avail = ww - ke - (e1 - e0)                       # what the heat must be at the last row
    diss = avail[-1] * step / step[-1]
    wall = {"step": step, "P_wall_mean_W": p, "ke_grains_J": ke, "erot_grains_J": np.zeros(10),
            "W_slide_J": 0.5 * diss, "W_roll_J": 0.25 * diss, "W_contacts_J": ww - ke,
            "W_damp_J": 0.05 * diss, "W_dissipated_J": diss}
    a = en.audit_whole_run(wall, 1e-6, e0, e1, heat="all")
    assert a["W_wall_J"] == pytest.approx(3.0 * 1000 * 1e-6, rel=1e-12, abs=0)
    assert a["dKE_J"] == pytest.approx(2e-6, rel=1e-12, abs=0)
    assert a["dE_elastic_J"] == pytest.approx(3e-5, rel=1e-12, abs=0)
    assert a["Q_J"] == pytest.approx(3e-3 - 2e-6 - 3e-5, rel=1e-12, abs=0)
    assert a["rel_error"] == pytest.approx(0.0, abs=1e-12)
    assert a["rel_error_coulomb"] == pytest.approx(-0.25, rel=1e-12, abs=0)
    assert a["W_damp_J"] == pytest.approx(0.05 * a["Q_J"], rel=1e-12, abs=0)
    wall["W_dissipated_J"] = 0.99 * diss
    assert en.audit_whole_run(wall, 1e-6, e0, e1, heat="all")["rel_error"] == pytest.approx(-0.01, rel=1e-12, abs=0)
    # a run that did not start from rest: its initial kinetic energy is taken off
    b = en.audit_whole_run(wall, 1e-6, e0, e1, heat="all", ke_start=5e-7)
    assert b["dKE_J"] == pytest.approx(1.5e-6, rel=1e-12, abs=0)
    # the series itself is left as it was
    assert wall["step"][0] == 100 and wall["W_dissipated_J"].size == 10
