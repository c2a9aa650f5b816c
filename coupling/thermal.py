"""The second thermal pass over a stored DEM run (SPEC 4): heat conduction through the
contact network of each instant, with the frictional heat of the DEM run as source.

Because the flow is quasi-static, slip is the evolution parameter: one DEM run at 10 m/s
serves every physical velocity V, with t_phys = slip / V; the heat per unit slip is the
same, only the time allowed for diffusion changes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import WALLS
from .network import (CholeskySolver, ImplicitNetwork, Links, default_backend, fill_reducing_order, grain_links,
                      ordered_backend, pair_pattern, permute_pattern)
from .store import Store


@dataclass
class NetworkSamples:
    """What the thermal pass needs from a store, per sample: slip, grain-grain links, the
    number of wall contacts of each grain, and the cumulative heat of each grain."""

    slip: np.ndarray            # (ns,) m
    links: list                 # ns x (i, j) node indices of grain-grain contacts
    wall_contacts: np.ndarray   # (ns, n) contacts of each grain with either wall
    heat: np.ndarray            # (ns, n) J, cumulative frictional heat of each grain
    heat_walls: np.ndarray      # (ns,) J, cumulative heat of the wall atoms (goes to the rock)
    y: np.ndarray               # (ns, n) heights of the grains
    mass: np.ndarray            # (n,)
    # with points=True (the rock pass): per sample, {wall kind: (grain index, contact x)};
    # per wall kind, the x of its atoms and their cumulative heat, (ns, atoms of that wall)
    wall_points: list | None = None
    wall_x: dict | None = None
    wall_heat: dict | None = None
    # the union pattern of samples k, k + 1 (network.pair_pattern), made on first use and kept
    # for every velocity of a pass over these samples (see pair_pattern_of)
    pairs: dict = field(default_factory=dict, repr=False, compare=False)


def index_of_grains(store: Store) -> np.ndarray:
    g = store.grains
    idx = np.full(store.ids.max() + 1, -1, dtype=np.int64)
    idx[store.ids[g]] = np.arange(int(g.sum()))
    return idx


def load_samples(store: Store, points: bool = False) -> NetworkSamples:
    g = store.grains
    idx = index_of_grains(store)
    n = int(g.sum())
    ns = store.steps.size
    links, walls, wall_points = [], np.zeros((ns, n)), []
    cols = store.contact_columns(("id1", "id2", "kind") + (("cx",) if points else ()))
    off = store.offsets
    for k in range(ns):
        c = {key: v[off[k]:off[k + 1]] for key, v in cols.items()}
        lk, wk = grain_links(c["id1"], c["id2"], c["kind"], idx, 1.0)
        links.append((lk.i, lk.j))
        for w in WALLS:
            walls[k] += np.bincount(wk[w], minlength=n)
        if points:
            wall_points.append({w: (wk[w], c["cx"][c["kind"] == w]) for w in WALLS})
    heat = store.field("heat_J")
    w = store.wall()
    slip = np.interp(store.steps, w["step"], w["slip_m"], left=0.0)
    extra = {}
    if points:
        x = store.field("x")
        extra = {"wall_points": wall_points,
                 "wall_x": {kd: x[:, store.type == kd] for kd in WALLS},
                 "wall_heat": {kd: heat[:, store.type == kd] for kd in WALLS}}
    out = NetworkSamples(slip=slip, links=links, wall_contacts=walls, heat=heat[:, g],
                         heat_walls=heat[:, ~g].sum(axis=1), y=store.field("y")[:, g], mass=store.mass[g],
                         **extra)
    check_samples(out, store.path)
    return out


def check_samples(ns: NetworkSamples, source) -> None:
    """Refuse samples a pass cannot interpolate between (coupling.stage.StageError naming
    ``source``): fewer than two, slip going back, an interval without slip in which heat was
    still created (the pass skips such intervals: their heat would be lost), temperatures'
    inputs that are not finite."""
    from .stage import StageError
    n = len(ns.slip)
    if n < 2:
        raise StageError(f"{source}: {n} sample(s): a thermal pass interpolates between samples and needs at least 2")
    ds = np.diff(ns.slip)
    for name, arr in (("heat_J", ns.heat), ("y", ns.y), ("slip", ns.slip)):
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.nonzero(bad.reshape(n, -1).any(axis=1))[0][0])
            raise StageError(f"{source}: sample {k} has non-finite {name} values")
    if np.any(ds < 0):
        k = int(np.nonzero(ds < 0)[0][0])
        raise StageError(f"{source}: the slip goes back from sample {k} ({ns.slip[k] * 1e6:g} um) to sample {k + 1} "
                         f"({ns.slip[k + 1] * 1e6:g} um)")
    grew = (ns.heat[1:].sum(axis=1) + ns.heat_walls[1:]) - (ns.heat[:-1].sum(axis=1) + ns.heat_walls[:-1])
    lost = (ds <= 0) & (grew > 0)
    if lost.any():
        k = int(np.nonzero(lost)[0][0])
        raise StageError(f"{source}: samples {k} and {k + 1} are at the same slip ({ns.slip[k] * 1e6:g} um) but "
                         f"{grew[k]:.3g} J of heat was created between them: an interval without slip cannot "
                         "carry it (a duplicated or mis-stepped dump)")


def subsampled(ns: NetworkSamples, stride: int) -> NetworkSamples:
    """Every ``stride``-th sample of ``ns`` (the first and, when the stride divides the count
    of intervals, the last included): what a DEM run dumping ``stride`` times less often
    would have stored, since the trajectory does not depend on the dump interval."""
    n_int = len(ns.slip) - 1
    if stride < 1 or n_int % stride:
        raise ValueError(f"a stride of {stride} samples does not divide the {n_int} sample intervals")
    sel = np.arange(0, n_int + 1, stride)
    pick = (lambda d: None if d is None else {w: v[sel] for w, v in d.items()})
    return NetworkSamples(slip=ns.slip[sel], links=[ns.links[k] for k in sel], wall_contacts=ns.wall_contacts[sel],
                          heat=ns.heat[sel], heat_walls=ns.heat_walls[sel], y=ns.y[sel], mass=ns.mass,
                          wall_points=None if ns.wall_points is None else [ns.wall_points[k] for k in sel],
                          wall_x=pick(ns.wall_x), wall_heat=pick(ns.wall_heat))


def interpolation_nodes(ns: NetworkSamples, k: int) -> tuple:
    """The node arrays of the links between samples k and k+1 (sample k's links, then sample
    k+1's) and the count of sample k's: for ``interpolated_links`` at several weights, made once."""
    (i0, j0), (i1, j1) = ns.links[k], ns.links[min(k + 1, len(ns.links) - 1)]
    return np.concatenate([i0, i1]), np.concatenate([j0, j1]), i0.size


def interpolated_links(ns: NetworkSamples, k: int, w: float, k_c: float, nodes: tuple | None = None) -> Links:
    """Links between samples k and k+1: each link of sample k weighs (1 - w) k_c and each of
    sample k+1 weighs w k_c (a link present in both keeps k_c): linear interpolation of
    the conductance matrix, which keeps it an M-matrix.  ``nodes``: ``interpolation_nodes(ns,
    k)``, when made before (the links then hold those very arrays)."""
    li, lj, n0 = interpolation_nodes(ns, k) if nodes is None else nodes
    return Links(li, lj, np.concatenate([np.full(n0, (1 - w) * k_c), np.full(li.size - n0, w * k_c)]))


def pair_pattern_of(ns: NetworkSamples, k: int, ordered: bool = False) -> dict:
    """network.pair_pattern of samples k and k + 1 (the last sample with itself), built once
    and kept in ``ns.pairs``: every velocity's pass reuses it.  The Laplacian values are link
    counts, kept as int32 (exact).  ``ordered``: the same in a fill-reducing order
    (network.fill_reducing_order, network.permute_pattern; ``perm[new] = old``), also kept."""
    key = (k, ordered)
    pat = ns.pairs.get(key)
    if pat is None:
        if ordered:
            base = pair_pattern_of(ns, k)
            pat = permute_pattern(base, fill_reducing_order(base["indptr"], base["indices"]))
            ns.pairs.pop((k, False), None)           # only the ordered one is used from now on
        else:
            (i0, j0), (i1, j1) = ns.links[k], ns.links[min(k + 1, len(ns.links) - 1)]
            pat = pair_pattern(i0, j0, i1, j1, ns.mass.size)
        for name in ("lap0", "lap1"):
            v = pat[name].astype(np.int32)
            if not np.array_equal(v, pat[name]):
                raise RuntimeError("pair_pattern_of: link counts are not integers")
            pat[name] = v
        pat["diag"] = pat["diag"].astype(np.int32)
        ns.pairs[key] = pat
    return pat


RULES = ("end", "mid")


def substep_weight(m: int, substeps: int, rule: str = "end") -> float:
    """Where sub-step m of a sample interval takes the network, as the weight w of sample k + 1
    in the interpolation (1 - w) sample k + w sample k + 1: at the sub-step's end ("end", the
    default: backward Euler in every term) or at its middle ("mid": the network averaged over
    the sub-step, since it varies linearly in time; a grain whose contacts are gone at the next
    sample keeps half of them over a single sub-step instead of none)."""
    if rule == "end":
        return (m + 1.0) / substeps
    if rule == "mid":
        return (m + 0.5) / substeps
    raise ValueError(f"network time rule {rule!r}: expected one of {RULES}")


def second_pass(ns: NetworkSamples, *, k_c: float, cp: float, velocity: float, substeps: int,
                t0: float = 300.0, t_wall: float = 300.0, report_slips=(), method: str = "pattern",
                backend: str | None = None, sweeps: int = 0, keep_factors: bool = True,
                threads: int | None = None, rule: str = "end") -> dict:
    """Integrate the network temperatures over the whole run for one physical velocity.

    Grains touching a wall exchange heat with it (held at t_wall) through k_c per contact.
    Returns the final temperatures, those at the report slips, and the energy balance:
    heat created in the grains = stored + lost to the walls (``energy_rel_error``).

    method "pattern": per sample, one sparsity pattern (the union of the links of the two
    samples it interpolates between, ``network.pair_pattern``) serves all its sub-steps; each
    sub-step fills the values a0 (1 - w) + a1 w and refactorises a Cholesky factorisation
    whose symbolic analysis is made once per sample (``backend``, by default "native": the
    project's Cholesky, coupling/native, on the pattern put once in an AMD order, the sub-steps'
    matrices of a sample factorised together on ``threads`` threads, default GOUGE_THREADS or 1;
    or a ``network.CholeskySolver`` of PETSc/CHOLMOD/scipy), with ``sweeps``
    steps of iterative refinement (none by default: on dry_H45 at 1 m/s the pass's energy
    error is 1.5e-14 without, 1.1e-14 with one, which cost 14 % of the pass).  The patterns, their orderings and (``keep_factors``) the
    symbolic analyses are kept in ``ns.pairs``: the passes of the other velocities only
    refactorise numerically, into value and factor arrays that every sample of the process
    shares (``_sample_buffers``).  method "lu": the former path (the links
    rebuilt, a matrix assembled and a sparse LU per sub-step, ``ImplicitNetwork.step``), kept
    as the reference of the tests and the "before" of bench-thermal.  Both solve the same
    systems; the answers agree to round-off.  ``rule``: where each sub-step takes the
    interpolated network (``substep_weight``: "end" or "mid").
    """
    if method == "lu":
        return _second_pass_lu(ns, k_c=k_c, cp=cp, velocity=velocity, substeps=substeps, t0=t0,
                               t_wall=t_wall, report_slips=report_slips, rule=rule)
    if method != "pattern":
        raise ValueError(f"unknown method {method!r}")
    backend = backend or default_backend()
    ordered = ordered_backend(backend)
    if threads is None:
        from .native import default_threads
        threads = default_threads()
    n = ns.mass.size
    C = ns.mass * cp
    T = np.full(n, t0)
    theta = T - t_wall                       # solved for T - t_wall (the boundary heat keeps its digits)
    to_walls = 0.0
    reports = {}
    want = sorted(report_slips)
    created = 0.0
    for k, dt, power in _intervals(ns, velocity, substeps):
        pat = pair_pattern_of(ns, k, ordered=ordered)
        perm = pat.get("perm", slice(None))                         # unknowns in the pattern's order
        diag = pat["diag"]
        Cp, wc0, wc1 = C[perm], ns.wall_contacts[k][perm], ns.wall_contacts[k + 1][perm]
        a0 = k_c * pat["lap0"]
        a0[diag] += Cp / dt + k_c * wc0
        a1 = k_c * pat["lap1"]
        a1[diag] += Cp / dt + k_c * wc1
        substeps_w = [substep_weight(m, substeps, rule) for m in range(substeps)]
        args = (pat, a0, a1, Cp, dt, theta[perm], power[perm], substeps_w, sweeps, keep_factors)
        ths = _native_sample(*args, threads) if backend == "native" else _petsc_sample(*args, backend)
        for w, th in zip(substeps_w, ths):
            to_walls += float(np.sum(k_c * ((1 - w) * wc0 + w * wc1) * th) * dt)
            created += power.sum() * dt
        theta = np.empty(n)
        theta[perm] = ths[-1]
        T = theta + t_wall
        while want and ns.slip[k + 1] >= want[0] - 1e-12:
            reports[want.pop(0)] = T.copy()
    T = theta + t_wall
    stored = float(np.sum(C * (T - t0)))
    return {"T": T, "reports": reports, "heat_created_J": created, "stored_J": stored,
            "to_walls_J": to_walls,
            "energy_rel_error": (stored + to_walls - created) / created if created else 0.0}


def _petsc_sample(pat, a0, a1, Cp, dt, th, src, ws, sweeps, keep, backend):
    """The sub-steps of one sample with a CholeskySolver (PETSc, CHOLMOD or scipy): each
    sub-step refills the values a0 (1 - w) + a1 w and refactorises numerically (the symbolic
    analysis made once per pattern).  Returns theta after each sub-step."""
    solver = pat.get(("solver", backend)) if keep else None
    if solver is None:
        solver = CholeskySolver(pat["indptr"], pat["indices"], backend=backend)
        if keep:
            pat[("solver", backend)] = solver               # its symbolic analysis serves every velocity
    data = solver.data
    out = []
    try:
        for w in ws:
            np.multiply(a0, 1.0 - w, out=data)                 # the values: one axpy on the pattern
            data += w * a1
            solver.refactor()
            th = solver.solve(Cp / dt * th + src, sweeps=sweeps)
            out.append(th)
    finally:
        if not keep:
            solver.destroy()
    return out


_BUFFERS: dict = {}


def _sample_buffers(kind: str, count: int, size: int) -> list:
    """``count`` arrays of at least ``size`` doubles, the same from one call to the next while
    they are large enough (grown by a quarter more than asked)."""
    bufs = _BUFFERS.get(kind, [])
    if len(bufs) < count or any(b.size < size for b in bufs[:count]):
        bufs = [np.empty(int(1.25 * size)) for _ in range(max(count, len(bufs)))]
        _BUFFERS[kind] = bufs
    return bufs[:count]


def _native_sample(pat, a0, a1, Cp, dt, th, src, ws, sweeps, keep, threads):
    """The sub-steps of one sample with the native Cholesky: the matrices of all sub-steps
    (a0 (1 - w) + a1 w) factorised together (on ``threads`` threads: they do not depend on
    the temperatures), then the sub-steps solved in turn.  Returns theta after each sub-step."""
    from .native import Cholesky
    chol = pat.get(("solver", "native")) if keep else None
    if chol is None:
        chol = Cholesky(pat["indptr"], pat["indices"])          # the analysis: once per pattern
        if keep:
            pat[("solver", "native")] = chol
    # the values and factors of the sub-steps in the process's arrays, refilled by every sample
    # (new arrays per sample would cost their page faults each time: as much as the arithmetic)
    values = [buf[:a0.size] for buf in _sample_buffers("values", len(ws), a0.size)]
    factors = [buf[:chol.nnz_factor] for buf in _sample_buffers("factors", len(ws), chol.nnz_factor)]
    for v, w in zip(values, ws):
        np.multiply(a0, 1.0 - w, out=v)
        v += a1 * w
    chol.factor_many(values, factors=factors, threads=threads)
    out = []
    for m in range(len(ws)):
        b = Cp / dt * th + src
        th = chol.solve_with(factors[m], b)
        if sweeps:
            import scipy.sparse as sp
            A = sp.csr_matrix((values[m], pat["indices"], pat["indptr"]), shape=(th.size, th.size))
            for _ in range(sweeps):
                th = th + chol.solve_with(factors[m], b - A @ th)
        out.append(th)
    if not keep:
        chol.close()
    return out


def _intervals(ns: NetworkSamples, velocity: float, substeps: int):
    """The sample intervals of a pass: (k, sub-step dt, per-grain heat power in W, uniform
    between samples k and k + 1), skipping intervals of no slip."""
    for k in range(len(ns.slip) - 1):
        ds = ns.slip[k + 1] - ns.slip[k]
        if ds <= 0:
            continue
        yield k, ds / velocity / substeps, (ns.heat[k + 1] - ns.heat[k]) / (ds / velocity)


def _second_pass_lu(ns: NetworkSamples, *, k_c: float, cp: float, velocity: float, substeps: int,
                    t0: float = 300.0, t_wall: float = 300.0, report_slips=(), rule: str = "end") -> dict:
    """second_pass(method="lu"): the former path, links and an LU per sub-step.

    Grains touching a wall exchange heat with it (held at t_wall) through k_c per contact.
    Returns the final temperatures, those at the report slips, and the energy balance:
    heat created in the grains = stored + lost to the walls (``energy_rel_error``).
    """
    n = ns.mass.size
    C = ns.mass * cp
    net = ImplicitNetwork(C)
    T = np.full(n, t0)
    to_walls = 0.0
    reports = {}
    want = sorted(report_slips)
    created = 0.0
    for k, dt, power in _intervals(ns, velocity, substeps):
        for m in range(substeps):
            w = substep_weight(m, substeps, rule)
            links = interpolated_links(ns, k, w, k_c)
            D = k_c * ((1 - w) * ns.wall_contacts[k] + w * ns.wall_contacts[k + 1])
            T, qb = net.step(T, dt, links, source=power, to_boundary=D, t_boundary=t_wall)
            to_walls += qb
            created += power.sum() * dt
        while want and ns.slip[k + 1] >= want[0] - 1e-12:
            reports[want.pop(0)] = T.copy()
    stored = float(np.sum(C * (T - t0)))
    return {"T": T, "reports": reports, "heat_created_J": created, "stored_J": stored,
            "to_walls_J": to_walls,
            "energy_rel_error": (stored + to_walls - created) / created if created else 0.0}


def slice_corrected(T: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Temperatures minus the mean of their horizontal slice (SPEC 4 outputs)."""
    idx = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, edges.size - 2)
    sums = np.bincount(idx, weights=T, minlength=edges.size - 1)
    counts = np.bincount(idx, minlength=edges.size - 1)
    means = np.where(counts > 0, sums / np.maximum(counts, 1), 0.0)
    return T - means[idx]


def slice_stats(T: np.ndarray, y: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of T in each slice (NaN where empty)."""
    idx = np.searchsorted(edges, y, side="right") - 1
    nsl = edges.size - 1
    ok = (idx >= 0) & (idx < nsl)
    cnt = np.bincount(idx[ok], minlength=nsl)
    s1 = np.bincount(idx[ok], weights=T[ok], minlength=nsl)
    s2 = np.bincount(idx[ok], weights=T[ok] ** 2, minlength=nsl)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(cnt > 0, s1 / cnt, np.nan)
        var = np.where(cnt > 0, s2 / cnt - mean ** 2, np.nan)
    return mean, np.sqrt(np.maximum(var, 0.0))
