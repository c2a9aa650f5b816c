"""The second thermal pass with the wall rock (SPEC 5): the grain network of each instant of a
stored DEM run, coupled to a rock on each side, for one physical velocity.

Same time rescaling as coupling.thermal.second_pass (t = slip / V, network interpolated
between samples, heat of the DEM run as source), but the grains touching a wall exchange
heat with the rock surface at their contact points, and the heat the DEM run gave the wall
atoms (their half of the grain-wall contact heat) enters the rock at those atoms.  The
lower rock is fixed; the upper rock moves with the upper wall, so a point x of the gouge
frame is at x - slip (mod L) in the upper rock's frame.  Each rock is either the 2D FEM rock
(fem.coupled.rock_operators) or the reference study's 1D chain (fem.coupled.chain_operators).
"""
from __future__ import annotations

import numpy as np

from coupling.geometry import WALL_BOTTOM as LOWER, WALL_TOP as UPPER, WALLS   # wall kinds of the store
from coupling.thermal import NetworkSamples, interpolated_links, interpolation_nodes, substep_weight
from .coupled import CoupledStep, RockOperators


UM = 1e-6
# The pass's refinement steps (CoupledStep): none on the grain system, one on each rock.  On
# thermal_rock at 1 m/s (FEM rocks) the energy error is -1.2e-13 with one on both, -2.3e-13
# with these, -1.0e-12 with none; the grains' refinement costs 6 % of an FEM sub-step, 12 %
# of a chain one.
SWEEPS = {"sweeps": 0, "rock_sweeps": 1}


def _frame(x: np.ndarray, slip: float, kind: int) -> np.ndarray:
    return np.asarray(x, float) - (slip if kind == UPPER else 0.0)


def rock_size(scene: dict, *, length: float, d50: float, slip: float) -> dict:
    """Rock geometry of a scene's [rock] section: depth (depth_um, or depth_factor x
    sqrt(alpha t_run) of the slowest velocity), mesh sizes at the interface and far away,
    grading depth."""
    rk = scene["rock"]
    alpha = scene["material"]["diffusivity_m2_per_s"]
    t_run = slip / min(scene["thermal"]["velocities_m_per_s"])
    depth = rk["depth_um"] * UM or rk["depth_factor"] * float(np.sqrt(alpha * t_run))
    h_i = rk["h_interface_d50"] * d50
    return {"length": length, "depth": depth, "h_i": h_i, "h_far": max(rk["h_far_um"] * UM, h_i),
            "grading": rk["grading_fraction"] * depth}


def build_rocks(scene: dict, size: dict, slab: float, kinds) -> tuple[dict, object]:
    """Operators of the rock ``kinds`` ("fem", "chain") for a slab of thickness ``slab`` (k and
    rho c_p x slab, the grains' per-slab convention), far boundary at the initial temperature.
    Returns ({kind: RockOperators}, the FEM RockMesh or None)."""
    from .coupled import chain_operators, rock_operators
    from .mesh import build_rock_mesh
    from coupling.material import rho_cp as volumetric_heat_capacity
    mat = scene["material"]
    k = mat["conductivity_W_per_mK"] * slab
    rho_cp = volumetric_heat_capacity(mat) * slab
    t_far = mat["initial_temperature_K"]
    ops, rock = {}, None
    if "fem" in kinds:
        # the rock's operators are serial (lumped P1, factorised once per dt): under mpirun every
        # rank builds them whole, on its own communicator; the ranks share the grain system's solve
        from mpi4py import MPI
        rock = build_rock_mesh(size["length"], size["depth"], size["h_i"], size["h_far"], grading_depth=size["grading"],
                               comm=MPI.COMM_SELF)
        ops["fem"] = rock_operators(rock, conductivity=k, rho_cp=rho_cp, t_far=t_far)
    if "chain" in kinds:
        ops["chain"] = chain_operators(length=size["length"], depth=size["depth"], h_interface=size["h_i"],
                                       h_far=size["h_far"], conductivity=k, rho_cp=rho_cp, t_far=t_far,
                                       growth=scene["rock"]["chain_growth"])
    return ops, rock


def wall_contacts(ns: NetworkSamples, k: int, w: int, k_c: float) -> tuple:
    """(grain index, x in the frame of rock w, conductance) of the wall-w contacts of sample k."""
    g, x = ns.wall_points[k][w]
    return g, _frame(x, ns.slip[k], w), np.full(g.size, k_c)


def common_interval(ns: NetworkSamples) -> float:
    """The slip between samples that intervals within 1e-9 of it are taken to be: the round-off
    of the slip interpolation (~3e-12 of dry_H45's 5 um) would otherwise give every interval
    its own dt, and the rocks would be factorised again for each."""
    gaps = np.diff(ns.slip)
    return float(np.median(gaps[gaps > 0])) if np.any(gaps > 0) else 0.0


def interval_substeps(ns: NetworkSamples, k: int, *, k_c: float, velocity: float, substeps: int,
                      ds_common: float | None = None) -> tuple[float, list]:
    """The sub-steps of sample interval k (k to k + 1) at ``velocity``: (dt, a list of
    CoupledStep.steps dicts, each with ``created_W``, the heat power of the DEM run that the
    sub-step receives).  Links and wall contacts are those of both samples, weighted by
    interpolation ((1 - w) k_c and w k_c at sub-step weight w); the links' node arrays and
    the contact grain and point arrays are the same objects in every sub-step (only the
    conductances change), so that CoupledStep.steps makes their geometry once and factorises
    the sub-steps together.
    ``ds_common``: a slip interval that one within 1e-9 of it is taken to be (one dt per pass)."""
    ds = ns.slip[k + 1] - ns.slip[k]
    if ds_common and abs(ds - ds_common) <= 1e-9 * ds_common:
        ds = ds_common
    dt = ds / velocity / substeps
    power = (ns.heat[k + 1] - ns.heat[k]) / (ds / velocity)                  # W per grain
    wall_power = {w: (ns.wall_heat[w][k + 1] - ns.wall_heat[w][k]) / (ds / velocity) for w in WALLS}
    created = float(power.sum() + sum(p.sum() for p in wall_power.values()))
    pts, sources = [], []
    for w in WALLS:
        a, b = wall_contacts(ns, k, w, k_c), wall_contacts(ns, k + 1, w, k_c)
        pts.append((np.concatenate([a[0], b[0]]), np.concatenate([a[1], b[1]]), a[0].size))
        sources.append((_frame(ns.wall_x[w][k], ns.slip[k], w), wall_power[w]))
    subs = []
    nodes = interpolation_nodes(ns, k)                                 # made once for the sub-steps
    for m in range(substeps):
        wgt = substep_weight(m, substeps)
        contacts = [(g, x, np.where(np.arange(g.size) < na, (1 - wgt) * k_c, wgt * k_c)) for g, x, na in pts]
        subs.append({"links": interpolated_links(ns, k, wgt, k_c, nodes), "k_c": k_c, "contacts": contacts,
                     "source": power, "rock_sources": sources, "created_W": created})
    return dt, subs


def rock_pass(ns: NetworkSamples, lower: RockOperators, upper: RockOperators, *, k_c: float, cp: float,
              velocity: float, substeps: int, t0: float = 300.0, report_slips=(), progress=None,
              method: str = "schur", samples: int | None = None) -> dict:
    """Integrate grains + both rocks over the whole run at ``velocity``.

    Returns the final grain and rock temperatures, those at the report slips, and the
    energy terms: created (grains + wall atoms) = stored in grains + stored in rocks + out
    through the far boundaries (``energy_rel_error``), and the share of the created heat
    that went into the rock (``rock_heat_fraction``).

    method "schur": fem.coupled.CoupledStep (rocks factorised once per dt, grains + the rock
    interface solved each step); "monolithic": fem.coupled.MonolithicStep, the former one-LU
    step (the same answer to round-off; kept for comparisons and benches).  ``samples``: stop
    after that many sample intervals (benches)."""
    if ns.wall_points is None:
        raise ValueError("the samples carry no wall contact points (load_samples(..., points=True))")
    rocks = (lower, upper)
    C = ns.mass * cp
    if method == "schur":
        step = CoupledStep(C, lower, upper, **SWEEPS)
    elif method == "monolithic":
        from .coupled import MonolithicStep
        step = MonolithicStep(C, lower, upper)
    else:
        raise ValueError(f"unknown method {method!r}")
    T = np.full(C.size, t0)
    T_r = [np.full(r.K.shape[0], t0) for r in rocks]
    created = far_out = 0.0
    reports, want = {}, sorted(report_slips)
    nsamp = len(ns.slip)
    ds_common = common_interval(ns)
    for k in range(nsamp - 1 if samples is None else min(samples, nsamp - 1)):
        if ns.slip[k + 1] - ns.slip[k] <= 0:
            continue
        dt, subs = interval_substeps(ns, k, k_c=k_c, velocity=velocity, substeps=substeps, ds_common=ds_common)
        for sub, (T, T_r, e) in zip(subs, step.steps(T, T_r, dt, subs)):
            far_out += sum(e["far_out_J"])
            created += sub["created_W"] * dt
        while want and ns.slip[k + 1] >= want[0] - 1e-12:
            reports[want.pop(0)] = (T.copy(), [t.copy() for t in T_r])
        if progress:
            progress(k + 1, nsamp - 1)
    stored_g = float(np.sum(C * (T - t0)))
    stored_r = [float(np.sum(r.M * (t - t0))) for r, t in zip(rocks, T_r)]
    into_rock = sum(stored_r) + far_out
    return {"T": T, "T_rocks": T_r, "reports": reports, "heat_created_J": created, "stored_grains_J": stored_g,
            "stored_rocks_J": stored_r, "far_out_J": far_out,
            "rock_heat_fraction": into_rock / created if created else 0.0,
            "energy_rel_error": (stored_g + into_rock - created) / created if created else 0.0}


def depth_profile(ops: RockOperators, T: np.ndarray, nbins: int = 60, depth: float | None = None):
    """Laterally averaged rock temperature versus depth below the interface: (depth, T) of
    the dofs binned in depth (mean of the dofs in each bin; empty bins dropped)."""
    depth = depth or ops.depth
    y = ops.coords[:, 1]
    if ops.kind == "chain":
        sel = y <= depth
        return y[sel], T[sel]
    edges = np.linspace(0.0, depth, nbins + 1)
    idx = np.searchsorted(edges, y, side="right") - 1
    ok = (idx >= 0) & (idx < nbins)
    cnt = np.bincount(idx[ok], minlength=nbins)
    s = np.bincount(idx[ok], weights=T[ok], minlength=nbins)
    y_m = np.bincount(idx[ok], weights=y[ok], minlength=nbins)
    has = cnt > 0
    return y_m[has] / cnt[has], s[has] / cnt[has]
