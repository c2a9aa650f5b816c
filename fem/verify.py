"""Verification of the rock the coupled passes use: the lumped P1 operators of
fem.coupled.rock_operators (assembled with dolfinx, made periodic, far dofs eliminated),
stepped with backward Euler exactly as fem.coupled.CoupledStep steps its rock block
(fem.coupled.RockStep), against exact half-space solutions:

- ``dirichlet``: surface held at 1300 K from 300 K, T = 300 + 1000 erfc(y / 2 sqrt(alpha t));
- ``flux``: constant flux Q into the surface, T = 300 + 2 Q/k sqrt(alpha t) ierfc(y / 2 sqrt(alpha t)).

Both start from the exact field at T0 (no initial jump) and run to T1 on a WIDTH x DEPTH
periodic strip of uniform size h.  L2 errors over the mesh, integrated with a 6 x 6 point
collapsed Gauss rule per triangle (exact to degree 10: far above the P1 field's); observed
rates in h (small dt) and in dt (fine mesh).

CLI (``make verify-rock``)::

    python -m fem.verify --out results/verify_rock/verify.json

exits 1 with a message when a rate falls below its threshold (MIN_RATE_H, MIN_RATE_DT).
Used by the thermal_rock stage (``verify`` subcommand), which reports the rates."""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.special import erfc

ALPHA, K = 1e-6, 2.9
RHO_CP = K / ALPHA
T0, T1 = 1e-6, 5e-6                      # start from the exact field at T0 (no initial jump)
DEPTH = 10 * np.sqrt(ALPHA * T1)
WIDTH = 2e-6
Q = 1e9                                   # W/m2 into the rock (flux case)
#: thresholds of the CLI: lumped P1 is second order in h, backward Euler first order in dt
MIN_RATE_H, MIN_RATE_DT = 1.7, 0.8
OPERATORS = ("fem.coupled.rock_operators (dolfinx P1 stiffness, lumped mass, periodic, far dofs eliminated) "
             "+ backward Euler (fem.coupled.RockStep = the rock block of fem.coupled.CoupledStep)")
CASES = ("dirichlet", "flux")


def ierfc_np(z):
    return np.exp(-z * z) / np.sqrt(np.pi) - z * erfc(z)


def exact(case: str, y, t, *, conductivity: float = K, diffusivity: float = ALPHA):
    z = np.asarray(y) / (2 * np.sqrt(diffusivity * t))
    if case == "dirichlet":
        return 300.0 + 1000.0 * erfc(z)
    if case == "flux":
        return 300.0 + 2 * Q / conductivity * np.sqrt(diffusivity * t) * ierfc_np(z)
    raise ValueError(f"case must be one of {CASES}, got {case!r}")


# collapsed (Duffy) Gauss rule on the reference triangle (0,0), (1,0), (0,1)
_g, _w = np.polynomial.legendre.leggauss(6)
_g, _w = 0.5 * (_g + 1.0), 0.5 * _w
_U, _V = np.meshgrid(_g, _g, indexing="ij")
_XI, _ETA = _U.ravel(), (_V * (1.0 - _U)).ravel()
_WQ = (np.outer(_w, _w) * (1.0 - _U)).ravel()                       # sums to 1/2
_N = np.stack([1.0 - _XI - _ETA, _XI, _ETA], axis=1)                 # (nq, 3) P1 basis values


def l2_error(ops, T_free: np.ndarray, exact_fn) -> float:
    """||T_h - exact||_L2 over the rock mesh of ``ops`` (the P1 field of the free dofs, far
    dofs at t_far); ``exact_fn(x, y)`` vectorised."""
    vals = np.where(ops.cells >= 0, np.asarray(T_free)[np.maximum(ops.cells, 0)], ops.t_far)   # (nc, 3)
    X = ops.cell_xy                                                                            # (nc, 3, 2)
    det = np.abs((X[:, 1, 0] - X[:, 0, 0]) * (X[:, 2, 1] - X[:, 0, 1])
                 - (X[:, 2, 0] - X[:, 0, 0]) * (X[:, 1, 1] - X[:, 0, 1]))
    xq = np.einsum("qa,cad->cqd", _N, X)                                                       # (nc, nq, 2)
    e = vals @ _N.T - exact_fn(xq[..., 0], xq[..., 1])
    return float(np.sqrt(np.sum(det[:, None] * _WQ[None, :] * e * e)))


def operators(h: float, *, conductivity: float = K, diffusivity: float = ALPHA, comm=None):
    """The production rock operators on the verification strip of uniform size h."""
    from mpi4py import MPI
    from .coupled import rock_operators
    from .mesh import build_rock_mesh

    depth = 10 * np.sqrt(diffusivity * T1)
    rock = build_rock_mesh(WIDTH, depth, h, h, comm=comm or MPI.COMM_SELF)
    return rock_operators(rock, conductivity=conductivity, rho_cp=conductivity / diffusivity, t_far=300.0)


def run(h: float, nsteps: int, case: str, *, conductivity: float = K, diffusivity: float = ALPHA, ops=None):
    """Step the lumped rock from T0 to T1 with ``nsteps`` steps; returns (ops, T, L2 error)."""
    from .coupled import RockStep, uniform_surface_power

    if case not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    ops = ops or operators(h, conductivity=conductivity, diffusivity=diffusivity)
    kw = dict(conductivity=conductivity, diffusivity=diffusivity)
    dt = (T1 - T0) / nsteps
    step = RockStep(ops, dt, t_surface=1300.0 if case == "dirichlet" else None)
    power = uniform_surface_power(ops, Q) if case == "flux" else None
    T = exact(case, ops.coords[:, 1], T0, **kw)
    for _ in range(nsteps):
        T = step.step(T, power)
    return ops, T, l2_error(ops, T, lambda x, y: exact(case, y, T1, **kw))


def rates(errors) -> np.ndarray:
    e = np.asarray(errors, float)
    return np.log2(e[:-1] / e[1:])


def study(case: str = "dirichlet", h_divisions=(20, 40, 80), h_steps: int = 1000,
          dt_steps=(4, 8, 16), dt_division: int = 160, *, conductivity: float = K,
          diffusivity: float = ALPHA) -> dict:
    """Errors and observed rates: in h at a small dt (h_steps steps), in dt on the mesh of
    ``dt_division`` divisions of the depth (one mesh, its operators assembled once)."""
    kw = dict(conductivity=conductivity, diffusivity=diffusivity)
    depth = 10 * np.sqrt(diffusivity * T1)
    eh = [run(depth / n, h_steps, case, **kw)[2] for n in h_divisions]
    fine = operators(depth / dt_division, **kw)
    et = [run(depth / dt_division, n, case, ops=fine, **kw)[2] for n in dt_steps]
    return {"case": case, "h_m": [depth / n for n in h_divisions], "L2_h_K_m": eh, "rate_h": rates(eh).tolist(),
            "dt_s": [(T1 - T0) / n for n in dt_steps], "L2_dt_K_m": et, "rate_dt": rates(et).tolist()}


def verification(h_divisions=(20, 40, 80), dt_steps=(4, 8, 16), *, h_steps: int = 1000, dt_division=None,
                 cases=CASES, conductivity: float = K, diffusivity: float = ALPHA,
                 min_rate_h: float = MIN_RATE_H, min_rate_dt: float = MIN_RATE_DT) -> dict:
    """Every case's study, the thresholds and the failures (empty list: passed)."""
    t0 = time.time()
    dt_division = dt_division or 2 * int(h_divisions[-1])
    out = {"operators": OPERATORS, "conductivity_W_per_mK": conductivity, "diffusivity_m2_per_s": diffusivity,
           "t0_s": T0, "t1_s": T1, "width_m": WIDTH, "h_steps": h_steps, "dt_division": dt_division,
           "min_rate_h": min_rate_h, "min_rate_dt": min_rate_dt, "cases": {}}
    failures = []
    for case in cases:
        r = study(case, tuple(int(n) for n in h_divisions), h_steps, tuple(int(n) for n in dt_steps), dt_division,
                  conductivity=conductivity, diffusivity=diffusivity)
        out["cases"][case] = r
        for name, key, lo in (("h", "rate_h", min_rate_h), ("dt", "rate_dt", min_rate_dt)):
            bad = [x for x in r[key] if not x >= lo]
            if bad:
                failures.append(f"{case}: L2 rate in {name} {', '.join(f'{x:.3f}' for x in r[key])} "
                                f"below the threshold {lo}")
    out["failures"] = failures
    out["passed"] = not failures
    out["wall_clock_s"] = round(time.time() - t0, 3)
    return out


def main(argv=None) -> int:
    from pathlib import Path
    from coupling.scene import write_json

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, type=Path, help="verify.json")
    p.add_argument("--h-divisions", type=int, nargs="+", default=[20, 40, 80], help="divisions of the depth (h study)")
    p.add_argument("--dt-steps", type=int, nargs="+", default=[4, 8, 16], help="time steps (dt study)")
    p.add_argument("--min-rate-h", type=float, default=MIN_RATE_H)
    p.add_argument("--min-rate-dt", type=float, default=MIN_RATE_DT)
    args = p.parse_args(argv)
    res = verification(args.h_divisions, args.dt_steps, min_rate_h=args.min_rate_h, min_rate_dt=args.min_rate_dt)
    for case, r in res["cases"].items():
        print(f"[verify-rock] {case}: L2 {', '.join(f'{e:.3e}' for e in r['L2_h_K_m'])} K m -> rates in h "
              f"{', '.join(f'{x:.3f}' for x in r['rate_h'])}; L2 {', '.join(f'{e:.3e}' for e in r['L2_dt_K_m'])} "
              f"-> rates in dt {', '.join(f'{x:.3f}' for x in r['rate_dt'])}", file=sys.stderr)
    if not res["passed"]:
        print("[verify-rock] FAILED: " + "; ".join(res["failures"]), file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, res)
    print(f"[verify-rock] passed ({res['wall_clock_s']:.1f} s): {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
