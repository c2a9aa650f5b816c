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
    assert a["W_wall_J"] == pytest.approx(3.0 * 700 * 1e-6, rel=1e-6, abs=0)
    assert a["W_slide_J"] == pytest.approx(0.25 * a["Q_J"], rel=1e-6, abs=0)
    # 10 % of the available work not turned into heat -> -0.1
    wall["W_roll_J"] = 0.65 * (ww - ke)
    assert en.audit(wall, 1e-6, rows)["rel_error"] == pytest.approx(-0.1, rel=1e-6, abs=0)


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
    assert en.hertz_elastic_energy(np.array([2.0, 1.0]), np.array([0.5, 1.0])) == pytest.approx(0.4 * 2.0, rel=1e-6, abs=0)
    assert en.adiabatic_temperature(np.array([1074.0]), np.array([1.0]), 1074.0)[0] == pytest.approx(301.0, rel=1e-6, abs=0)
