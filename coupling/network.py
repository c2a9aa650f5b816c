"""The grain thermal network (SPEC 4): grains are nodes with a heat capacity, mechanical
contacts are links of constant conductance k_c (W/K per contact of the slab).

Pure functions of arrays, and an implicit (backward Euler) integrator that is stable at
any time step, keeps every temperature within the range of its sources and boundaries
(the system matrix is an M-matrix) and conserves energy to the round-off of a direct
solve.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .geometry import CONTACT_GRAINS, WALLS


@dataclass
class Links:
    """Undirected links i-j (indices into the node arrays) with conductances k (W/K)."""

    i: np.ndarray
    j: np.ndarray
    k: np.ndarray

    def __post_init__(self):
        self.i = np.asarray(self.i, dtype=np.int64)
        self.j = np.asarray(self.j, dtype=np.int64)
        self.k = np.broadcast_to(np.asarray(self.k, dtype=float), self.i.shape).copy()


def grain_links(id1, id2, kind, index_of: np.ndarray, k_c: float) -> tuple[Links, dict]:
    """Split contacts into grain-grain links and grain-wall links.

    ``index_of`` maps an atom id to its node index (-1 for wall atoms).  Returns the
    grain-grain links and, per wall kind (geometry.WALLS), the node index of each grain
    touching that wall (one entry per contact).
    """
    kind = np.asarray(kind)
    gg = kind == CONTACT_GRAINS
    links = Links(index_of[np.asarray(id1)[gg]], index_of[np.asarray(id2)[gg]], k_c)
    walls = {}
    for w in WALLS:
        sel = kind == w
        a, b = index_of[np.asarray(id1)[sel]], index_of[np.asarray(id2)[sel]]
        walls[w] = np.where(a >= 0, a, b)
    return links, walls


def laplacian(links: Links, n: int) -> sp.csr_matrix:
    """Weighted graph Laplacian: (L T)_i = sum_j k_ij (T_i - T_j)."""
    i, j, k = links.i, links.j, links.k
    off = sp.coo_matrix((np.concatenate([-k, -k]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                        shape=(n, n)).tocsr()
    diag = np.bincount(i, weights=k, minlength=n) + np.bincount(j, weights=k, minlength=n)
    return (off + sp.diags(diag)).tocsr()


def steady_state(links: Links, n: int, fixed: np.ndarray, t_fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Temperatures with nodes ``fixed`` held at ``t_fixed`` and no sources.

    Returns (T, q_fixed): T has NaN for nodes not connected to any fixed node (their
    steady temperature is undefined); q_fixed[m] is the heat flow (W) entering the
    network at fixed node m.
    """
    fixed = np.asarray(fixed, dtype=np.int64)
    L = laplacian(links, n)
    is_fixed = np.zeros(n, bool)
    is_fixed[fixed] = True
    T = np.full(n, np.nan)
    T[fixed] = t_fixed
    # nodes connected to a fixed node (through any path)
    ncomp, label = sp.csgraph.connected_components(L, directed=False)
    anchored = np.isin(label, np.unique(label[fixed]))
    free = np.nonzero(anchored & ~is_fixed)[0]
    if free.size:
        A = L[free][:, free]
        b = -L[free][:, fixed] @ T[fixed]
        T[free] = spla.spsolve(A.tocsc(), b)
    Tz = np.nan_to_num(T)
    q_fixed = (L[fixed] @ Tz)
    return T, q_fixed


def effective_conductivity(links: Links, n: int, y: np.ndarray, *, y_low: float, y_high: float,
                           t_low: float, t_high: float, length: float, slab: float) -> dict:
    """SPEC 4 steps 1-2: hold nodes with y > y_high at t_high and y < y_low at t_low,
    relax the others, and turn the steady flux into a conductivity (W/m/K):
    k_eff = (Q / (L t)) * (y_high - y_low) / (t_high - t_low)."""
    hot = np.nonzero(y > y_high)[0]
    cold = np.nonzero(y < y_low)[0]
    if hot.size == 0 or cold.size == 0:
        raise ValueError("no node above y_high or below y_low")
    fixed = np.concatenate([hot, cold])
    T, q = steady_state(links, n, fixed, np.concatenate([np.full(hot.size, t_high), np.full(cold.size, t_low)]))
    q_in, q_out = q[: hot.size].sum(), -q[hot.size:].sum()
    k_eff = q_in / (length * slab) * (y_high - y_low) / (t_high - t_low)
    return {"k_eff": float(k_eff), "heat_in_W": float(q_in), "heat_out_W": float(q_out), "T": T,
            "free_nodes_unconnected": int(np.count_nonzero(np.isnan(T)))}


class ImplicitNetwork:
    """Backward-Euler steps of C dT/dt = -(L + D) T + D T_b + S for a network whose links
    may change every step.

    C: heat capacity of each node (J/K); D: conductance of each node to its boundary
    (W/K), the boundary held at T_b; S: heat sources (W).  The matrix C/dt + L + D is a
    symmetric M-matrix with non-negative row sums, so the step is stable at any dt, keeps
    T within [min(T, T_b, ...), max(...)] when S = 0, and (for a direct solve) conserves
    sum(C T) + boundary heat to round-off.
    """

    def __init__(self, capacity: np.ndarray):
        self.C = np.asarray(capacity, dtype=float)
        self.n = self.C.size

    def step(self, T: np.ndarray, dt: float, links: Links, *, source: np.ndarray | None = None,
             to_boundary: np.ndarray | None = None, t_boundary: float | np.ndarray = 0.0):
        """One step; returns (T_new, heat_to_boundary_J) for this step."""
        L = laplacian(links, self.n)
        D = np.zeros(self.n) if to_boundary is None else np.asarray(to_boundary, float)
        A = sp.diags(self.C / dt + D) + L
        # solve for theta = T - T_ref (T_ref: a uniform boundary temperature) so that the
        # small differences that carry the boundary heat in stiff cases keep their digits
        t_ref = float(t_boundary) if np.isscalar(t_boundary) else 0.0
        rhs = self.C / dt * (T - t_ref) + D * (t_boundary - t_ref)
        if source is not None:
            rhs = rhs + source
        theta = solve_refined(A, rhs)
        q_b = float(np.sum(D * (theta - (t_boundary - t_ref))) * dt)
        return theta + t_ref, q_b


def solve_refined(A: sp.spmatrix, b: np.ndarray, sweeps: int = 2) -> np.ndarray:
    """Sparse LU solve with iterative refinement: the residual, whose sum is the energy
    error of a step, is brought down to round-off even when C/dt << k_c (stiff cases)."""
    lu = spla.splu(A.tocsc())
    x = lu.solve(b)
    for _ in range(sweeps):
        x = x + lu.solve(b - A @ x)
    return x


def contact_conductance(network: dict, kc_file) -> float:
    """k_c of a scene's network passes (W/K per contact of the slab): the scene's own
    ``network.k_c_W_per_K``, or, when that is 0, the calibrated value of ``kc_file``
    (kc_calibration.json of the kc_calibration stage)."""
    if network["k_c_W_per_K"] > 0:
        return float(network["k_c_W_per_K"])
    from .scene import read_json
    if kc_file is None or str(kc_file) == "none":
        raise FileNotFoundError("network.k_c_W_per_K = 0 asks for the calibrated k_c, but no kc_calibration.json was given")
    return float(read_json(kc_file)["k_c_W_per_K"])
