"""Energy audit of a shear run (SPEC 3) and adiabatic temperatures.

The upper wall gives the grains the power P = -(F_x V + F_y v_y) (F: contact force of the
grains on the wall), integrated exactly in the DEM run (block means of every step).  All
of it goes into kinetic energy, elastic energy and dissipation.  The frictional heat
created, Q = W_slide + W_roll, must equal W_wall - dKE - dE_elastic up to the dissipation
of the contact model that is not friction (normal damping, tangential and rolling spring
energy dropped when a contact opens or its limit falls): that share is the audit error.
"""
from __future__ import annotations

import numpy as np


def cumulative_wall_work(step: np.ndarray, p_mean: np.ndarray, dt: float) -> np.ndarray:
    """W_wall at each row: sum of (block mean power) x (steps of the block) x dt.

    Row k holds the mean over the steps (step[k-1], step[k]]; the first block starts at 0.
    """
    blocks = np.diff(np.concatenate([[0], step]))
    return np.cumsum(p_mean * blocks * dt)


def hertz_elastic_energy(fn: np.ndarray, overlap: np.ndarray) -> float:
    """Normal elastic energy of Hertz contacts, 2/5 F_n delta each (J)."""
    return float(0.4 * np.sum(fn * overlap))


def audit(wall: dict, dt: float, rows: np.ndarray, e_el_start: float = 0.0, e_el_end: float = 0.0) -> dict:
    """Audit over the rows selected by ``rows`` (a boolean mask: an interval of the run).

    Returns the terms (J, per slab) and ``rel_error = (Q - (W_wall - dKE - dE_el)) /
    (W_wall - dKE - dE_el)``.  ``W_contacts_J`` (the heat fix's sum of F.v dt over contact
    sides, at half-step velocities) is a diagnostic only: its time centring is first order,
    so it is not used in the balance.
    """
    idx = np.nonzero(rows)[0]
    a, b = idx[0], idx[-1]
    ww = cumulative_wall_work(wall["step"], wall["P_wall_mean_W"], dt)
    ke = wall["ke_grains_J"] + wall["erot_grains_J"]
    q = wall["W_slide_J"] + wall["W_roll_J"]
    w_wall = ww[b] - ww[a]
    d_ke = ke[b] - ke[a]
    d_el = e_el_end - e_el_start
    w_c = wall["W_contacts_J"][b] - wall["W_contacts_J"][a]
    heat = q[b] - q[a]
    available = w_wall - d_ke - d_el
    return {"W_wall_J": float(w_wall), "dKE_J": float(d_ke), "dE_elastic_J": float(d_el),
            "W_contacts_J": float(w_c), "Q_J": float(heat),
            "W_slide_J": float(wall["W_slide_J"][b] - wall["W_slide_J"][a]),
            "W_roll_J": float(wall["W_roll_J"][b] - wall["W_roll_J"][a]),
            "rel_error": float((heat - available) / available)}


def adiabatic_temperature(heat: np.ndarray, mass: np.ndarray, cp: float, t0: float = 300.0) -> np.ndarray:
    """T = T0 + Q / (m c_p) for each grain (no conduction)."""
    return t0 + heat / (mass * cp)
