"""The grain thermal network (SPEC 4): grains are nodes with a heat capacity, mechanical
contacts are links of constant conductance k_c (W/K per contact of the slab).

Pure functions of arrays, and an implicit (backward Euler) integrator that is stable at
any time step, keeps every temperature within the range of its sources and boundaries
(the system matrix is an M-matrix) and conserves energy to the round-off of a direct
solve.
"""
from __future__ import annotations

import hashlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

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


# -- one sparsity pattern per pair of samples, a Cholesky factorisation reused ---------------------
def pair_pattern(i0, j0, i1, j1, n: int) -> dict:
    """The union pattern (CSR, sorted, full symmetric, diagonal included) of the Laplacians of
    two link sets, and each Laplacian's values on it (unit conductance per link; a link listed
    twice counts twice, as in ``laplacian``): ``indptr, indices, diag`` (position of each
    diagonal entry) and ``lap0, lap1`` (aligned with ``indices``).  Built once per pair of
    samples; every matrix a0 (1 - w) + a1 w of the interpolated network lives on it."""
    i0, j0, i1, j1 = (np.asarray(a, dtype=np.int64) for a in (i0, j0, i1, j1))
    m0, m1 = i0.size, i1.size
    d = np.arange(n, dtype=np.int64)
    rows = np.concatenate([i0, j0, i1, j1, d])
    cols = np.concatenate([j0, i0, j1, i1, d])
    one0 = np.zeros(rows.size)
    one0[: 2 * m0] = -1.0
    one1 = np.zeros(rows.size)
    one1[2 * m0: 2 * (m0 + m1)] = -1.0
    indptr, indices, lap0, lap1 = _coo_to_csr(n, rows, cols, one0, one1)
    row_of = np.repeat(np.arange(n), np.diff(indptr))
    diag = np.nonzero(indices == row_of)[0]
    if diag.size != n:
        raise RuntimeError("pair_pattern: a diagonal entry is missing")
    lap0[diag] = 0.0
    lap1[diag] = 0.0
    lap0[diag] = -np.bincount(row_of, weights=lap0, minlength=n)
    lap1[diag] = -np.bincount(row_of, weights=lap1, minlength=n)
    return {"indptr": indptr, "indices": indices, "diag": diag, "lap0": lap0, "lap1": lap1}


class CholeskySolver:
    """Solves with a symmetric positive-definite matrix whose values change on a fixed CSR
    pattern: ``data`` (the matrix values, aligned with ``indices``) is written in place by the
    caller, ``refactor()`` asks for a new numeric factorisation that reuses the symbolic
    analysis (ordering, elimination tree) made on the first solve.

    backend "native" (the project's own numeric Cholesky, coupling/native/sparse_cholesky.c,
    on a matrix already in a fill-reducing order, ``fill_reducing_order``: the analysis once,
    then only the arithmetic per refactorisation), "native-amd" (the same, the matrix put in
    that order here, once per pattern), "cholmod" (PETSc's interface to SuiteSparse
    CHOLMOD), "petsc" (PETSc's own Cholesky, AMD ordering) or "petsc-natural" (PETSc's own on
    a matrix already in a fill-reducing order), through petsc4py on COMM_SELF with the matrix
    sharing ``data``; "splu" (scipy's LU, factorised afresh each time) when neither is there.
    ``solve`` adds ``sweeps`` steps of iterative refinement (residual b - A x with the same
    values): the residual's sum is the energy error of a network step."""

    def __init__(self, indptr, indices, data=None, backend: str = "cholmod"):
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int32)
        self.indices = np.ascontiguousarray(indices, dtype=np.int32)
        self.n = self.indptr.size - 1
        self.data = np.zeros(self.indices.size) if data is None else np.ascontiguousarray(data, dtype=float)
        self.A = sp.csr_matrix((self.data, self.indices, self.indptr), shape=(self.n, self.n), copy=False)
        self.data = self.A.data                  # (the very array scipy holds)
        if self.data.size and not np.shares_memory(self.A.data, self.data):      # scipy must share the values array
            raise RuntimeError("CholeskySolver: scipy copied the values")
        self.backend = backend
        self._fresh = False
        if backend == "splu":
            self._lu = None
            return
        if backend in ("native", "native-amd"):
            from . import native
            self._perm = self._src = None
            indptr, indices = self.indptr, self.indices
            if backend == "native-amd":                  # ordered here, once per pattern
                self._perm = fill_reducing_order(indptr, indices)
                indptr, indices, self._src = permuted(indptr, indices, self._perm)
            self._native = native.Cholesky(indptr, indices)
            self._fresh = True
            return
        from petsc4py import PETSc
        self._petsc = PETSc
        if backend == "mpi":
            self._init_mpi(PETSc)
            return
        self.M = PETSc.Mat().createAIJWithArrays((self.n, self.n), (self.indptr, self.indices, self.data),
                                                 comm=PETSc.COMM_SELF)
        self.M.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        self.M.setOption(PETSc.Mat.Option.SPD, True)
        self.ksp = PETSc.KSP().create(PETSc.COMM_SELF)
        self.ksp.setOperators(self.M)
        self.ksp.setType("preonly")
        pc = self.ksp.getPC()
        pc.setType("cholesky")
        if backend == "cholmod":
            pc.setFactorSolverType("cholmod")
        elif backend in ("petsc", "petsc-natural"):
            pc.setFactorSolverType("petsc")
            # "petsc-natural": the matrix comes ordered (fill_reducing_order)
            pc.setFactorOrdering("amd" if backend == "petsc" else "natural")
            # PETSc's own factorisation takes pivots below 1e-12 for zero; an isolated grain's
            # pivot is C/dt, which may be far below that (stiff cases): accept every positive one
            pc.setFactorPivot(zeropivot=1e-300)
        else:
            raise ValueError(f"unknown backend {backend!r}")
        self._x = PETSc.Vec().createSeq(self.n, comm=PETSc.COMM_SELF)
        self._b = PETSc.Vec().createSeq(self.n, comm=PETSc.COMM_SELF)
        self._fresh = True                       # the first solve factorises

    # -- backend "mpi": the matrix distributed over PETSc.COMM_WORLD, MUMPS's parallel Cholesky --
    def _init_mpi(self, PETSc):
        """Every rank holds the whole pattern and values (the caller fills ``data`` the same on
        all); the matrix is one PETSc matrix over COMM_WORLD whose rows are split in contiguous
        blocks, factorised by MUMPS (Cholesky) across the ranks; ``solve`` gathers the whole
        solution on every rank, so the caller's loop stays the serial one."""
        comm = PETSc.COMM_WORLD
        size, rank = comm.getSize(), comm.getRank()
        # MUMPS's ordering: AMD (ICNTL(7) = 0) analyses a sample's pattern of dry_H45 x 4 in
        # 94 ms against 260 ms for its default choice, the numeric factorisations as fast
        # (67 ms); a user's -mat_mumps_icntl_7 wins
        opts = PETSc.Options()
        if not opts.hasName("mat_mumps_icntl_7"):
            opts["mat_mumps_icntl_7"] = 0
        bounds = np.linspace(0, self.n, size + 1).round().astype(int)
        self._lo, self._hi = int(bounds[rank]), int(bounds[rank + 1])
        lo, hi = self._lo, self._hi
        self._lptr = (self.indptr[lo:hi + 1] - self.indptr[lo]).astype(np.int32)
        self._lidx = self.indices[self.indptr[lo]:self.indptr[hi]]
        self.M = PETSc.Mat().createAIJ(((hi - lo, self.n), (hi - lo, self.n)), comm=comm)
        self.M.setPreallocationCSR((self._lptr, self._lidx))
        self.M.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        self.M.setOption(PETSc.Mat.Option.SPD, True)
        self._fill_mpi()
        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOperators(self.M)
        self.ksp.setType("preonly")
        pc = self.ksp.getPC()
        pc.setType("cholesky")
        pc.setFactorSolverType("mumps")
        self._x = self.M.createVecRight()
        self._b = self.M.createVecLeft()
        self._gather, self._full = PETSc.Scatter.toAll(self._x)
        self._fresh = True

    def _fill_mpi(self):
        lo, hi = self._lo, self._hi
        self.M.zeroEntries()
        self.M.setValuesCSR(self._lptr, self._lidx, self.data[self.indptr[lo]:self.indptr[hi]],
                            addv=self._petsc.InsertMode.INSERT_VALUES)
        self.M.assemble()

    def _solve_mpi(self, b):
        self._b.setArray(b[self._lo:self._hi])
        self.ksp.solve(self._b, self._x)
        self._gather.scatter(self._x, self._full, addv=self._petsc.InsertMode.INSERT_VALUES,
                             mode=self._petsc.ScatterMode.FORWARD)
        return self._full.getArray().copy()

    def refactor(self):
        """The values changed (in ``data``): factorise again (numerically) before the next solve."""
        if self.backend == "mpi":
            self._fill_mpi()                     # same pattern: MUMPS redoes only the numeric part
            self.ksp.setOperators(self.M)
            return
        if self.backend == "splu":
            self._lu = None
            return
        if self.backend in ("native", "native-amd"):
            self._fresh = True
            return
        self.M.stateIncrease()
        self.ksp.setOperators(self.M)

    def _solve1(self, b):
        if self.backend == "splu":
            if self._lu is None:
                self._lu = spla.splu(self.A.tocsc())
            return self._lu.solve(b)
        if self.backend in ("native", "native-amd"):
            if self._fresh:
                self._native.factor(self.data if self._src is None else self.data[self._src])
                self._fresh = False
            if b.ndim == 2:                              # several right-hand sides (columns)
                if self._perm is None:
                    return self._native.solve_many_with(self._native._factor, b)
                x = np.empty_like(b)
                x[self._perm] = self._native.solve_many_with(self._native._factor, b[self._perm])
                return x
            if self._perm is None:
                return self._native.solve(b)
            x = np.empty(self.n)
            x[self._perm] = self._native.solve(b[self._perm])
            return x
        if self.backend == "mpi":
            return self._solve_mpi(b)
        self._b.setArray(b)
        self.ksp.solve(self._b, self._x)
        return self._x.getArray().copy()

    def solve(self, b: np.ndarray, sweeps: int = 1) -> np.ndarray:
        b = np.asarray(b, float)
        x = self._solve1(b)
        for _ in range(sweeps):
            x += self._solve1(b - self.A @ x)
        return x

    def batch(self, values: list, sweeps: int = 1, factors: list | None = None, threads: int = 1) -> list:
        """The native backends: several value sets on this pattern (each aligned with
        ``indices``, as ``data``) factorised together (``native.Cholesky.factor_many``, the
        symbolic analysis of this solver), one function ``solve(b)`` per set, with ``sweeps``
        steps of iterative refinement on its own values.  ``factors``: arrays of at least
        ``nnz_factor`` values to factorise into (kept by the caller across patterns)."""
        if self.backend not in ("native", "native-amd"):
            raise ValueError(f"CholeskySolver.batch needs a native backend, not {self.backend!r}")
        nat = self._native
        src, perm = self._src, self._perm
        outs = None if factors is None else [f[:nat.nnz_factor] for f in factors[:len(values)]]
        facs = nat.factor_many([v if src is None else np.asarray(v)[src] for v in values], factors=outs,
                               threads=threads)

        def solver(v, f):
            A = sp.csr_matrix((v, self.indices, self.indptr), shape=(self.n, self.n), copy=False)

            def one(b):
                if perm is None:
                    return nat.solve_with(f, b)
                x = np.empty(self.n)
                x[perm] = nat.solve_with(f, b[perm])
                return x

            def solve(b):
                x = one(b)
                for _ in range(sweeps):
                    x += one(b - A @ x)
                return x
            return solve
        return [solver(v, f) for v, f in zip(values, facs)]

    @property
    def nnz_factor(self) -> int:
        """Entries of the Cholesky factor (native backends)."""
        return self._native.nnz_factor

    def destroy(self):
        if self.backend in ("native", "native-amd"):
            self._native.close()
        elif self.backend != "splu":
            self.ksp.destroy()
            self.M.destroy()
            self._x.destroy()
            self._b.destroy()
            if self.backend == "mpi":
                self._gather.destroy()
                self._full.destroy()


class OrderCache:
    """Fill-reducing orders by sparsity pattern (``key``: a hash of its indptr and indices),
    kept in a file from one process to the next: the passes of a run's other velocities have
    the same patterns (sample by sample) and skip their orderings.  An order found here is the
    one ``fill_reducing_order`` made for that very pattern; and any order gives the same
    solutions (only the fill depends on it), so a stale file can only cost time."""

    def __init__(self):
        self.orders, self.hits, self.misses = {}, 0, 0
        self.used: set = set()                 # the keys this process looked up: what save() keeps

    @staticmethod
    def key(indptr, indices) -> str:
        h = hashlib.blake2b(digest_size=16)
        h.update(np.ascontiguousarray(indptr, dtype=np.int32).tobytes())
        h.update(np.ascontiguousarray(indices, dtype=np.int32).tobytes())
        return h.hexdigest()

    @classmethod
    def load(cls, path) -> "OrderCache":
        """The orders of ``path`` (an empty cache when there is no such file)."""
        cache = cls()
        if Path(path).exists():
            try:
                with np.load(path) as f:
                    offs, perms = f["offsets"], f["perms"]
                    for k, key in enumerate(f["keys"]):
                        cache.orders[str(key)] = perms[offs[k]:offs[k + 1]].astype(np.int64)
            except (OSError, ValueError, KeyError, IndexError) as e:     # unreadable: made again
                print(f"[orders] {path}: not an order file ({e}); the orders are made afresh", file=sys.stderr)
                cache.orders = {}
        return cache

    def save(self, path) -> None:
        """The orders this process looked up or made into ``path`` (written under another
        name, then renamed): the orders of a store that is gone do not pile up."""
        path = Path(path)
        keys = sorted(self.used)
        sizes = [self.orders[k].size for k in keys]
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp.npz")       # passes side by side: one each
        np.savez(tmp, keys=np.array(keys, dtype="U32"), offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                 perms=np.concatenate([self.orders[k] for k in keys]).astype(np.int32) if keys else np.zeros(0, np.int32))
        tmp.rename(path)


_order_cache: OrderCache | None = None


def use_order_cache(cache: OrderCache | None) -> None:
    """Let ``fill_reducing_order`` look its orders up in ``cache`` (and add those it makes);
    None: no cache."""
    global _order_cache
    _order_cache = cache


def fill_reducing_order(indptr, indices) -> np.ndarray:
    """An approximate-minimum-degree ordering of a symmetric CSR pattern (PETSc's AMD; the
    identity without petsc4py): perm[new] = old.  With an ``OrderCache`` in use
    (``use_order_cache``), a pattern met before takes its order from there."""
    n = len(indptr) - 1
    cache = _order_cache
    if cache is not None:
        key = cache.key(indptr, indices)
        perm = cache.orders.get(key)
        if perm is not None and _is_permutation(perm, n):
            cache.hits += 1
            cache.used.add(key)
            return perm.copy()
    perm = _amd_order(indptr, indices, n)
    if cache is not None:
        cache.orders[key] = perm.copy()
        cache.misses += 1
        cache.used.add(key)
    return perm


def _is_permutation(perm: np.ndarray, n: int) -> bool:
    """perm holds each of 0 .. n-1 once (an order read from a file is checked before use)."""
    return (perm.size == n and (n == 0 or (perm.min() >= 0 and perm.max() < n))
            and bool(np.all(np.bincount(perm, minlength=n) == 1)))


def _amd_order(indptr, indices, n: int) -> np.ndarray:
    try:
        from petsc4py import PETSc
    except ImportError:
        return np.arange(n)
    indptr = np.ascontiguousarray(indptr, dtype=PETSc.IntType)
    indices = np.ascontiguousarray(indices, dtype=PETSc.IntType)
    M = PETSc.Mat().createAIJWithArrays((n, n), (indptr, indices, np.ones(indices.size)), comm=PETSc.COMM_SELF)
    rp, cp = M.getOrdering("amd")
    perm = rp.getIndices().astype(np.int64)
    rp.destroy()
    cp.destroy()
    M.destroy()
    return perm


def _coo_to_csr(n, rows, cols, a, b):
    """(indptr, indices, a, b) of COO entries with two value arrays, columns sorted within
    rows, duplicates summed: the native helper (linear time), else scipy.  Entries summing to
    zero are kept (a pattern is the union of both arrays' entries)."""
    from . import native
    if native.available():
        return native.coo_to_csr(n, rows, cols, a, b)
    zero = np.zeros(len(rows))
    p0 = sp.coo_matrix((zero if a is None else a, (rows, cols)), shape=(n, n)).tocsr()
    p1 = sp.coo_matrix((zero if b is None else b, (rows, cols)), shape=(n, n)).tocsr()
    p0.sum_duplicates()
    p1.sum_duplicates()
    if not (np.array_equal(p0.indptr, p1.indptr) and np.array_equal(p0.indices, p1.indices)):
        raise RuntimeError("coo_to_csr: the two value arrays did not land on one pattern")
    return p0.indptr.astype(np.int32), p0.indices.astype(np.int32), p0.data.copy(), p1.data.copy()


def permuted(indptr, indices, perm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A CSR pattern (distinct entries) with rows and columns in the order ``perm``
    (perm[new] = old): (indptr, indices, src), src[k] the old position of new entry k, so
    that values move by one gather, ``values[src]``."""
    n = len(indptr) - 1
    nnz = len(indices)
    inv = np.empty(n, np.int64)
    inv[np.asarray(perm, np.int64)] = np.arange(n)
    row_of = np.repeat(np.arange(n), np.diff(indptr))
    # each entry tagged with its index (exact in a double), carried to its new place
    new_ptr, new_idx, src, _ = _coo_to_csr(n, inv[row_of], inv[np.asarray(indices)],
                                           np.arange(nnz, dtype=float), None)
    if src.size != nnz:                      # (the entries are distinct: a loss shows in the count)
        raise RuntimeError("permuted: entries lost")
    return new_ptr, new_idx, src.astype(np.int64)


def permute_pattern(pat: dict, perm: np.ndarray) -> dict:
    """pair_pattern ``pat`` with rows and columns in the order ``perm`` (perm[new] = old):
    the same keys, values moved with their entries, and ``perm``."""
    n = len(pat["indptr"]) - 1
    indptr, indices, src = permuted(pat["indptr"], pat["indices"], perm)
    row_of = np.repeat(np.arange(n), np.diff(indptr))
    diag = np.nonzero(indices == row_of)[0]
    out = {"indptr": indptr, "indices": indices, "diag": diag, "perm": np.asarray(perm, np.int64)}
    for key in ("lap0", "lap1"):
        out[key] = pat[key][src]
    return out


def mpi_size() -> int:
    """The ranks this process runs among (1 unless started by an MPI launcher); read from the
    launcher's environment, so that a serial run never initialises MPI for it."""
    for key in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS"):
        if os.environ.get(key, "").isdigit():
            return int(os.environ[key])
    return 1


def mpi_rank() -> int:
    """This process's rank (0 when serial): the rank that writes a stage's files."""
    for key in ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", "SLURM_PROCID"):
        if os.environ.get(key, "").isdigit():
            return int(os.environ[key])
    return 0


def default_backend() -> str:
    """The network solver of the passes: "mpi" (MUMPS over COMM_WORLD) when started with
    several MPI ranks, else "native" when the project's library is built (``make setup``),
    else "petsc-natural" when petsc4py imports, else "splu"."""
    from . import native
    if mpi_size() > 1:                         # started under mpirun / srun with several ranks
        return "mpi"
    if native.available():
        return "native"
    if native.library_path().exists():         # built, but not loadable: say so once, then go on slower
        import warnings
        warnings.warn(f"the native Cholesky is not usable ({native.why_unavailable()}); "
                      "the passes use PETSc's", RuntimeWarning, stacklevel=2)
    try:
        import petsc4py.PETSc  # noqa: F401
    except ImportError:
        return "splu"
    return "petsc-natural"


def ordered_backend(backend: str) -> bool:
    """Whether ``backend`` factorises in the order it is given (the caller orders the
    matrix with ``fill_reducing_order`` first)."""
    return backend in ("native", "petsc-natural")
