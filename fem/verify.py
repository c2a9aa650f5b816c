"""Verification of the rock heat solver (fem.heat.RockHeat) against exact half-space
solutions: surface held at a fixed temperature (erfc) and constant surface flux (ierfc).
L2 errors are integrated with a raised quadrature degree; observed rates in h and dt.
Used by the tests and by the thermal_rock stage (which reports the rates)."""
from __future__ import annotations

import numpy as np
import ufl
from scipy.special import erfc

from .mesh import build_rock_mesh

ALPHA, K = 1e-6, 2.9
RHO_CP = K / ALPHA
T0, T1 = 1e-6, 5e-6                      # start from the exact field at T0 (no initial jump)
DEPTH = 10 * np.sqrt(ALPHA * T1)
WIDTH = 2e-6
Q = 1e9                                   # W/m2 into the rock (flux case)


def erfc_ufl(z):
    return 1 - ufl.erf(z)


def ierfc_np(z):
    return np.exp(-z * z) / np.sqrt(np.pi) - z * erfc(z)


def fixed_surface(x, t):
    return 300.0 + 1000.0 * erfc_ufl(x[1] / (2 * np.sqrt(ALPHA * t)))


def constant_flux(x, t):
    z = x[1] / (2 * np.sqrt(ALPHA * t))
    return 300.0 + 2 * Q / K * np.sqrt(ALPHA * t) * (ufl.exp(-z * z) / np.sqrt(np.pi) - z * erfc_ufl(z))


def run(h: float, nsteps: int, case: str, comm=None):
    """Solve from T0 to T1 on a WIDTH x DEPTH rock with uniform size h; returns (solver, L2 error)."""
    from mpi4py import MPI
    from .heat import RockHeat

    rock = build_rock_mesh(WIDTH, DEPTH, h, h, comm=comm or MPI.COMM_WORLD)
    dt = (T1 - T0) / nsteps
    if case == "dirichlet":
        s = RockHeat(rock, conductivity=K, rho_cp=RHO_CP, dt=dt, t_far=300.0, t_init=300.0,
                     interface="dirichlet", t_interface=1300.0)
        s.T_n.interpolate(lambda x: 300.0 + 1000.0 * erfc(x[1] / (2 * np.sqrt(ALPHA * T0))))
        exact, flux = fixed_surface, None
    elif case == "flux":
        s = RockHeat(rock, conductivity=K, rho_cp=RHO_CP, dt=dt, t_far=300.0, t_init=300.0)
        s.T_n.interpolate(lambda x: 300.0 + 2 * Q / K * np.sqrt(ALPHA * T0) * ierfc_np(x[1] / (2 * np.sqrt(ALPHA * T0))))
        exact, flux = constant_flux, Q
    else:
        raise ValueError(f"case must be 'dirichlet' or 'flux', got {case!r}")
    s.time = T0
    for _ in range(nsteps):
        s.step(flux)
    return s, s.l2_error(exact)


def rates(errors) -> np.ndarray:
    e = np.asarray(errors, float)
    return np.log2(e[:-1] / e[1:])


def study(case: str = "dirichlet", h_divisions=(20, 40, 80), h_steps: int = 1000,
          dt_steps=(4, 8, 16), dt_division: int = 160) -> dict:
    """Errors and observed rates: in h at a small dt, in dt on a fine mesh."""
    eh = [run(DEPTH / n, h_steps, case)[1] for n in h_divisions]
    et = [run(DEPTH / dt_division, n, case)[1] for n in dt_steps]
    return {"case": case, "h_m": [DEPTH / n for n in h_divisions], "L2_h_K_m": eh, "rate_h": rates(eh).tolist(),
            "dt_s": [(T1 - T0) / n for n in dt_steps], "L2_dt_K_m": et, "rate_dt": rates(et).tolist()}
