"""Monolithic coupling of the grain network with the meshed wall rock (SPEC 5).

One backward-Euler step solves grains and rock together:

    [ C/dt + L_g + D        -B^T        ] [T_g]   [C/dt T_g^n + S          ]
    [ -B          M/dt + K + B_r        ] [T_r] = [M/dt T_r^n + far terms   ]

- grains: heat capacities C, network Laplacian L_g, sources S (frictional heat);
- rock: P1 stiffness K and *lumped* mass M (so that the rock block is an M-matrix on the
  Delaunay meshes gmsh makes), periodic in x by merging the right-edge dofs into the
  left-edge ones, far boundary held at T_far (eliminated);
- each grain-wall contact c joins grain i to the rock surface point x_c through k_c: with
  phi_c the P1 basis values at x_c (they sum to 1), the flux k_c (T_i - phi_c . T_r) leaves
  the grain and enters the rock distributed by phi_c. D_ii = sum_c k_c, B = sum_c k_c
  phi_c e_i^T, B_r = sum_c k_c phi_c phi_c^T.

Why monolithic: the grain block is extremely stiff (tiny C, large k_c); a partitioned
scheme would need sub-iterations whose convergence degrades with exactly that stiffness,
while one direct solve of the block system is stable at any dt and conserves energy to
round-off: the coupling terms cancel in the sum of all equations because sum(phi_c) = 1.
The upper rock moves with the upper wall: contact x maps to x - slip (mod L) in its frame.

How it is solved (CoupledStep): the rock blocks M/dt + K are the same at every step of a
given dt, so they are factorised once per dt and eliminated exactly (through the contact
points, or through the interface dofs when a rock has only a few, like the chain); each step
solves the grains with one dense block per rock by a sparse Cholesky and then each rock by
triangular solves.  MonolithicStep, the former one-matrix LU per step, is the reference the
tests compare it with (the same answer to round-off).

RockStep steps one rock alone exactly as CoupledStep steps its rock block, with the matrix
factorised once: the discretisation fem/verify.py checks against exact solutions and the
bare rock solve of bench-rock.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from coupling.network import Links, laplacian, solve_refined
from .mesh import FAR, RockMesh


@dataclass
class RockOperators:
    """The rock's P1 operators on its periodic, reduced dof set (serial)."""

    K: sp.csr_matrix          # stiffness on free dofs
    M: np.ndarray             # lumped mass (rho c_p * area) on free dofs
    K_far: sp.csr_matrix      # coupling of free dofs to the far (Dirichlet) dofs
    n_far: int
    coords: np.ndarray        # (n_free, 2) coordinates of the free dofs
    full_to_free: np.ndarray  # (n_full,) index of each dolfinx dof in the free set (-1: far)
    cells: np.ndarray         # (n_cells, 3) free indices of each triangle's vertices (-1: far)
    cell_xy: np.ndarray       # (n_cells, 3, 2) vertex coordinates
    t_far: float
    length: float
    depth: float
    edges: tuple = ()          # interface edges sorted by x: (x_lo, x_hi, dof_lo, dof_hi)
    kind: str = "fem"          # "fem" (2D P1 mesh) or "chain" (1D chain, laterally uniform)


def rock_operators(rock: RockMesh, *, conductivity: float, rho_cp: float, t_far: float) -> RockOperators:
    """Assemble K and lumped M with dolfinx (serial), make them periodic and drop the far dofs."""
    import dolfinx
    import dolfinx.fem.petsc
    import ufl

    mesh = rock.mesh
    if mesh.comm.size != 1:
        raise NotImplementedError("the monolithic coupled step assembles on one rank")
    V = dolfinx.fem.FunctionSpace(mesh, ("CG", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    Kp = dolfinx.fem.petsc.assemble_matrix(dolfinx.fem.form(conductivity * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx))
    Kp.assemble()
    ip, jp, vals = Kp.getValuesCSR()
    n = V.dofmap.index_map.size_local
    K = sp.csr_matrix((vals, jp, ip), shape=(n, n))
    lump = dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(rho_cp * v * ufl.dx)).array.copy()
    xy = V.tabulate_dof_coordinates()[:, :2]
    # periodic merge: each right-edge dof -> the left-edge dof at the same height
    L = rock.length
    tol = 1e-9 * max(L, rock.depth)
    rep = np.arange(n)
    right = np.nonzero(np.abs(xy[:, 0] - L) < tol)[0]
    left = np.nonzero(np.abs(xy[:, 0]) < tol)[0]
    order_l = left[np.argsort(xy[left, 1])]
    order_r = right[np.argsort(xy[right, 1])]
    if order_l.size != order_r.size or not np.allclose(xy[order_l, 1], xy[order_r, 1], atol=tol):
        raise ValueError("left and right edges of the rock mesh do not match: not a periodic mesh")
    rep[order_r] = order_l
    keep = np.unique(rep)
    merged = np.searchsorted(keep, rep)                    # full dof -> merged dof
    P = sp.csr_matrix((np.ones(n), (np.arange(n), merged)), shape=(n, keep.size))
    Km = (P.T @ K @ P).tocsr()
    Mm = P.T @ lump
    cm = xy[keep]
    fdim = mesh.topology.dim - 1
    far_full = dolfinx.fem.locate_dofs_topological(V, fdim, rock.facet_tags.find(FAR))
    far = np.zeros(keep.size, bool)
    far[merged[far_full]] = True
    free = np.nonzero(~far)[0]
    free_index = np.full(keep.size, -1)
    free_index[free] = np.arange(free.size)
    full_to_free = free_index[merged]
    dm = V.dofmap.list.array.reshape(-1, 3)
    cells = full_to_free[dm]
    cell_xy = xy[dm]
    ops = RockOperators(K=Km[free][:, free].tocsr(), M=Mm[free], K_far=Km[free][:, far].tocsr(),
                        n_far=int(far.sum()), coords=cm[free], full_to_free=full_to_free, cells=cells,
                        cell_xy=cell_xy, t_far=t_far, length=L, depth=rock.depth)
    ops.edges = interface_edges(ops)
    return ops


def interface_edges(ops: RockOperators) -> tuple:
    """The mesh edges on the interface y = 0, sorted by x: (x_lo, x_hi, dof_lo, dof_hi)."""
    on = np.abs(ops.cell_xy[:, :, 1]) < 1e-12 * ops.depth
    cells = np.nonzero(on.sum(axis=1) == 2)[0]
    ab = np.array([np.nonzero(on[c])[0][:2] for c in cells])
    xa, xb = ops.cell_xy[cells, ab[:, 0], 0], ops.cell_xy[cells, ab[:, 1], 0]
    da, db = ops.cells[cells, ab[:, 0]], ops.cells[cells, ab[:, 1]]
    swap = xa > xb
    x_lo, x_hi = np.where(swap, xb, xa), np.where(swap, xa, xb)
    d_lo, d_hi = np.where(swap, db, da), np.where(swap, da, db)
    order = np.argsort(x_lo)
    return x_lo[order], x_hi[order], d_lo[order], d_hi[order]


def chain_operators(*, length: float, depth: float, h_interface: float, h_far: float, conductivity: float,
                    rho_cp: float, t_far: float, growth: float = 1.2) -> RockOperators:
    """The boundary of the reference study: a 1D chain of bulk-rock nodes under the whole
    interface (laterally uniform), spacing h_interface at the surface growing by ``growth``
    per node up to h_far, last node at ``depth`` held at t_far.  Lumped P1 in 1D (= finite
    volumes): node capacity rho_cp * length * (half the two spacings), conductance
    conductivity * length / spacing.  Every wall contact meets the surface node."""
    if not (0 < h_interface <= h_far and depth > h_interface and growth >= 1.0):
        raise ValueError(f"chain: need 0 < h_interface <= h_far < depth and growth >= 1, got "
                         f"h_interface={h_interface}, h_far={h_far}, depth={depth}, growth={growth}")
    z, h = [0.0], h_interface
    while z[-1] + h < depth - 0.5 * h:
        z.append(z[-1] + h)
        h = min(h * growth, h_far)
    z.append(depth)
    z = np.array(z)
    dz = np.diff(z)
    n = z.size - 1                                   # free nodes 0..n-1, node n is far
    g = conductivity * length / dz                   # conductance of each segment
    cap = rho_cp * length * 0.5 * (np.r_[0.0, dz] + np.r_[dz, 0.0])
    diag = np.r_[g, 0.0] + np.r_[0.0, g]
    K = sp.diags([diag[:n], -g[: n - 1], -g[: n - 1]], [0, 1, -1], shape=(n, n), format="csr")
    K_far = sp.csr_matrix((np.array([-g[-1]]), (np.array([n - 1]), np.array([0]))), shape=(n, 1))
    coords = np.c_[np.zeros(n), z[:n]]
    return RockOperators(K=K, M=cap[:n], K_far=K_far, n_far=1, coords=coords,
                         full_to_free=np.r_[np.arange(n), -1], cells=np.zeros((0, 3), int),
                         cell_xy=np.zeros((0, 3, 2)), t_far=t_far, length=length, depth=depth, kind="chain")


def edge_weights(ops: RockOperators, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The P1 basis values at the interface points (x mod L, 0) as (dof_lo, dof_hi, w): point p
    has value 1 - w[p] at free dof dof_lo[p] and w[p] at dof_hi[p] (the two ends of its edge).
    For a chain, every point is the surface node (dof 0)."""
    x = np.asarray(x, float)
    if ops.kind == "chain":
        z = np.zeros(x.size, np.int64)
        return z, z, np.zeros(x.size)
    x = np.mod(x, ops.length)
    x_lo, x_hi, d_lo, d_hi = ops.edges
    k = np.clip(np.searchsorted(x_lo, x, side="right") - 1, 0, x_lo.size - 1)
    w = np.clip((x - x_lo[k]) / (x_hi[k] - x_lo[k]), 0.0, 1.0)     # linear along the edge
    return d_lo[k], d_hi[k], w


def surface_interpolation(ops: RockOperators, x: np.ndarray) -> sp.csr_matrix:
    """Rows of P1 basis values at the interface points (x mod L, 0): an (n_points, n_free)
    matrix whose rows sum to 1 (far dofs are never on the interface); ``edge_weights`` as a
    matrix."""
    lo, hi, w = edge_weights(ops, x)
    rows = np.arange(w.size)
    return sp.csr_matrix((np.concatenate([1 - w, w]), (np.concatenate([rows, rows]), np.concatenate([lo, hi]))),
                         shape=(w.size, ops.K.shape[0]))


def _spread(lo, hi, w, values, n) -> np.ndarray:
    """phi^T values: each point's value shared by its two dofs (edge_weights), summed per dof."""
    values = np.asarray(values, float)
    return np.bincount(lo, weights=(1.0 - w) * values, minlength=n) + np.bincount(hi, weights=w * values, minlength=n)


class SPDFactor:
    """A factorisation of a symmetric positive-definite sparse matrix for repeated solves:
    the project's Cholesky in an AMD order (coupling.network.CholeskySolver "native-amd")
    when it is built, else scipy's sparse LU.  ``solve(b)`` takes one right-hand side or the
    columns of a 2D array."""

    def __init__(self, A: sp.spmatrix):
        from coupling.network import CholeskySolver, default_backend
        A = sp.csr_matrix(A)
        A.sum_duplicates()
        A.sort_indices()
        self._chol = self._lu = None
        if default_backend() == "native":
            self._chol = CholeskySolver(A.indptr, A.indices, A.data, backend="native-amd")
        else:
            self._lu = spla.splu(A.tocsc())

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, float)
        if self._lu is not None:
            return self._lu.solve(b)
        return self._chol.solve(b, sweeps=0)        # one right-hand side or the columns of b, at once


class _RockFactor:
    """What CoupledStep keeps of one rock for one dt: the rock block R0 = M/dt + K factorised
    (SPDFactor, like RockStep), its interface dofs s (surface_dofs: the only dofs a contact or a wall
    atom reaches) and X = (R0^-1)_ss, the interface block of its inverse (dense, symmetric
    positive definite: the rock's response at the interface to a unit surface power)."""

    def __init__(self, r: RockOperators, dt: float):
        n = r.K.shape[0]
        self.R0 = (sp.diags(r.M / dt) + r.K).tocsr()
        self.lu = SPDFactor(self.R0)
        self.s = surface_dofs(r)
        self.pos = np.full(n, -1, dtype=np.int64)
        self.pos[self.s] = np.arange(self.s.size)
        E = np.zeros((n, self.s.size))
        E[self.s, np.arange(self.s.size)] = 1.0
        X = self.lu.solve(E)[self.s]
        self.X = 0.5 * (X + X.T)
        self._S = None
        ii, jj = np.meshgrid(np.arange(self.s.size), np.arange(self.s.size), indexing="ij")
        self.square = (ii.ravel(), jj.ravel())                # the entries of a dense interface block
        self.far_rhs = -(r.K_far @ np.full(r.n_far, r.t_far))

    @property
    def S(self) -> np.ndarray:
        """The rock's Schur complement on its interface dofs, X^-1 (made on first use)."""
        if self._S is None:
            S = np.linalg.inv(self.X)
            self._S = 0.5 * (S + S.T)
        return self._S


class _ContactMap:
    """H = K_c^1/2 (I + K_c^1/2 W K_c^1/2)^-1 K_c^1/2 applied to vectors (``H @ v``), from the
    Cholesky factors of the middle matrix."""

    def __init__(self, sq, factors):
        self.sq, self.factors = sq, factors

    def __matmul__(self, v):
        from scipy.linalg import cho_solve
        return self.sq * cho_solve(self.factors, self.sq * np.asarray(v, float), check_finite=False)


class CoupledStep:
    """Backward-Euler steps of grains + the two rocks (lower, upper): the monolithic system
    (MonolithicStep) solved with the rock blocks factorised once per dt.

    For a given dt the rock blocks R0 = M/dt + K (far terms eliminated) do not change: each is
    factorised once (``_RockFactor``, kept for the last two dt) with X = (R0^-1)_ss on its
    interface dofs.  A step eliminates the rocks exactly: with y = R0^-1 b_r the rock alone,
    W = phi X phi^T the rock's reply at the contact points to unit contact powers, the
    contact powers are Q = H (T_g[contact grain] - phi y), H = (K_c^-1 + W)^-1 (computed as
    K_c^1/2 (I + K_c^1/2 W K_c^1/2)^-1 K_c^1/2, so that a contact of zero conductance is
    allowed), and the grains solve

        (C/dt + L_g + G^T H G) T_g = C/dt T_g^n + S_g + G^T H phi y

    (the grain network plus one dense block on the grains touching each rock: one sparse
    Cholesky, ``coupling.network.CholeskySolver``, its symbolic analysis reused while the
    pattern stays the same, with ``sweeps`` refinement steps, default one); then each rock
    R0 T_r = b_r + phi^T Q (a triangular solve pair, and ``rock_sweeps`` of refinement, default
    ``sweeps``).  The answer is the monolithic system's to round-off; the powers Q the grains
    lose are those the rocks receive, so the energy is conserved to the round-off of the
    solves."""

    def __init__(self, capacity: np.ndarray, lower: RockOperators, upper: RockOperators | None = None,
                 backend: str | None = None, sweeps: int = 1, rock_sweeps: int | None = None):
        from coupling.network import default_backend
        self.C = np.asarray(capacity, float)
        self.rocks = [r for r in (lower, upper) if r is not None]
        self.ng = self.C.size
        self.sizes = [self.ng] + [r.K.shape[0] for r in self.rocks]
        self.offsets = np.cumsum([0] + self.sizes)
        # the native Cholesky in an AMD order made once per pattern (else PETSc's own, AMD)
        self.backend = backend or {"native": "native-amd", "petsc-natural": "petsc", "mpi": "mpi"}.get(default_backend(), "splu")
        self.sweeps = sweeps
        self.rock_sweeps = sweeps if rock_sweeps is None else rock_sweeps
        self._factors = {}                                    # dt -> [_RockFactor per rock]
        self._solver = None                                   # the grain system's, while its pattern holds
        self._factor_pool = []                                # arrays for the native factors

    def factors(self, dt: float) -> list:
        f = self._factors.get(dt)
        if f is None:
            f = []
            for r in self.rocks:                              # one factor for a rock given twice
                same = [g for q, g in zip(self.rocks, f) if q is r]
                f.append(same[0] if same else _RockFactor(r, dt))
            if len(self._factors) >= 2:                       # keep the last two dt
                self._factors.pop(next(iter(self._factors)))
            self._factors[dt] = f
        return f

    def _assemble(self, rows, cols, vals, n) -> sp.csr_matrix:
        """The grain system's CSR matrix from COO entries (duplicates summed, columns sorted).
        The pattern of the last call is kept with where each entry lands (``slot``): while the
        entries keep their rows and columns (the sub-steps of one sample: the same arrays, which
        are kept, not copied, and must not change afterwards; or equal ones), the values are
        placed by one weighted bincount, without sorting."""
        cache = getattr(self, "_pattern", None)
        same = cache is not None and cache["n"] == n and cache["rows"] is rows and cache["cols"] is cols
        if not same and (cache is None or cache["n"] != n or cache["rows"].size != rows.size
                         or not (np.array_equal(cache["rows"], rows) and np.array_equal(cache["cols"], cols))):
            from coupling import native
            if native.available():                            # linear time (a counting sort)
                indptr, indices, _, _ = native.coo_to_csr(n, rows, cols)
                slot = native.coo_slots(indptr, indices, rows, cols)
            else:
                key = rows.astype(np.int64) * n + cols
                uniq, slot = np.unique(key, return_inverse=True)     # sorted by row, then column
                indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
                indices = (uniq % n).astype(np.int32)
            cache = {"n": n, "rows": rows, "cols": cols, "slot": slot,
                     "indptr": indptr, "indices": indices}
            self._pattern = cache
        data = np.bincount(cache["slot"], weights=vals, minlength=cache["indices"].size)
        return sp.csr_matrix((data, cache["indices"], cache["indptr"]), shape=(n, n), copy=False)

    def _grain_solver(self, A: sp.csr_matrix):
        """A CholeskySolver for A: the previous one with its values refilled when A has its
        pattern (its symbolic analysis reused), else a new one."""
        from coupling.network import CholeskySolver
        s = self._solver
        if s is not None and s.indices.size == A.indices.size and np.array_equal(s.indptr, A.indptr) \
                and np.array_equal(s.indices, A.indices):
            s.data[:] = A.data
            s.refactor()
            return s
        new = CholeskySolver(A.indptr, A.indices, A.data, backend=self.backend)
        if s is not None:
            s.destroy()
        self._solver = new
        return new

    def _grain_solves(self, mats: list) -> list:
        """One function ``solve(b)`` per grain system of ``mats`` (CSR matrices), each with
        ``self.sweeps`` steps of iterative refinement.  The native backend factorises them
        together (``CholeskySolver.batch``: the sub-steps of one sample share a pattern, their
        matrices do not depend on the temperatures), the analysis reused while the pattern
        holds, into factor arrays kept from one pattern to the next (fresh ones cost their
        page faults).  The other backends refactorise the solver per matrix, when its solve is
        called (in order)."""
        A0 = mats[0]
        same = all(m.indices.size == A0.indices.size and np.array_equal(m.indptr, A0.indptr)
                   and np.array_equal(m.indices, A0.indices) for m in mats[1:])
        if self.backend != "native-amd" or not same:
            def lazy(A):
                return lambda b: self._grain_solver(A).solve(b, sweeps=self.sweeps)
            return [lazy(A) for A in mats]
        from coupling.native import default_threads
        s = self._grain_solver(A0)
        pool = self._factor_pool
        while len(pool) < len(mats):
            pool.append(np.empty(0))
        for i in range(len(mats)):
            if pool[i].size < s.nnz_factor:
                pool[i] = np.empty(int(1.25 * s.nnz_factor))
        return s.batch([A.data for A in mats], sweeps=self.sweeps, factors=pool, threads=default_threads())

    def __del__(self):
        if getattr(self, "_solver", None) is not None:
            try:
                self._solver.destroy()
            except Exception:
                pass

    def step(self, T_g, T_rocks, dt, links: Links, k_c, contacts, source=None, rock_sources=None):
        """One step.  ``contacts[r] = (grain_index, x_in_rock_frame)`` for each rock r, with
        conductance ``k_c`` (one value, or one per contact when ``contacts[r]`` has a third
        item, the conductances); ``source`` (W) heats the grains, ``rock_sources[r] =
        (x_in_rock_frame, W)`` heats rock r at its surface (shared by the P1 basis values).
        Returns (T_g, [T_r...], energy terms dict)."""
        return self.steps(T_g, T_rocks, dt, [{"links": links, "k_c": k_c, "contacts": contacts, "source": source,
                                              "rock_sources": rock_sources}])[-1]

    def steps(self, T_g, T_rocks, dt, subs: list) -> list:
        """Consecutive steps of one dt, each described by a dict of ``step``'s arguments
        (links, k_c, contacts, source, rock_sources): their matrices are made first (they do
        not depend on the temperatures) and, when they share a pattern (the sub-steps of one
        network sample), factorised together; then the steps are solved in turn.  Returns
        (T_g, [T_r...], energy terms dict) after each step.

        A rock with far fewer interface dofs than grains touching it (8 x, e.g. the 1D chain:
        one) keeps its interface dofs s as unknowns instead, with its Schur complement S = X^-1
        on them: the grains then couple to those few dofs (sparse) rather than to each other
        (dense).  (Not for more dofs: on stiff cases the interface temperatures of that
        reduced system, from which the contact powers are taken, match the rock's own to
        cond(X) x eps only.)  The contact geometry (basis values, W = phi X phi^T) is made
        once per contact array: steps that pass the same arrays of grain indices and points
        (with other conductances) share it."""
        fac = self.factors(dt)
        geo = {}
        plans = [self._plan(fac, dt, s["links"], s["k_c"], s["contacts"], geo) for s in subs]
        mats = [self._assemble(p["rows"], p["cols"], p["vals"], p["n"]) for p in plans]
        solves = self._grain_solves(mats) if plans[0]["n"] else [None] * len(plans)
        out = []
        T_g = np.asarray(T_g, float)
        T_rocks = [np.asarray(t, float) for t in T_rocks]
        for s, p, solve in zip(subs, plans, solves):
            T_g, T_rocks, e = self._advance(fac, dt, p, solve, T_g, T_rocks, s.get("source"), s.get("rock_sources"))
            out.append((T_g, T_rocks, e))
        return out

    def _plan(self, fac, dt, links: Links, k_c, contacts, geo: dict) -> dict:
        """The grain system of one step (COO entries; unknowns: grains, then the interface dofs
        of the rocks coupled through them) and what its right-hand side and the rocks' updates
        need of each rock's coupling."""
        from scipy.linalg import cho_factor, solve_triangular
        ng = self.ng
        rows, cols, vals, couple = [], [], [], []
        n_tot = ng
        for r_i, (r, f, cont) in enumerate(zip(self.rocks, fac, contacts)):
            gi = np.asarray(cont[0], dtype=np.int64)
            if gi.size == 0:
                couple.append(None)
                continue
            kc = np.broadcast_to(np.asarray(cont[2] if len(cont) > 2 else k_c, float), gi.shape)
            key = (r_i, id(cont[0]), id(cont[1]))
            g = geo.get(key)
            if g is None:
                lo, hi, wt = edge_weights(r, cont[1])
                lo, hi = f.pos[lo], f.pos[hi]                 # on the interface dofs
                if np.any(lo < 0) or np.any(hi < 0):
                    raise ValueError("an interface point has a basis value at a dof off the interface")
                u, ui = np.unique(gi, return_inverse=True)    # grains touching this rock
                g = geo[key] = {"lo": lo, "hi": hi, "wt": wt, "u": u, "ui": ui, "dofs": 8 * f.s.size <= u.size}
            lo, hi, wt = g["lo"], g["hi"], g["wt"]
            if g["dofs"]:
                # interface dofs as unknowns: [C/dt + L + D, -K_c phi; -phi^T K_c, S + phi^T K_c phi],
                # phi's two entries per contact (1 - wt at lo, wt at hi) written out
                off = n_tot
                n_tot += f.s.size
                w0, w1 = 1.0 - wt, wt
                if g.get("dof_off") != off:                   # the entries' places, once per geometry
                    ii, jj = f.square
                    g["dof_off"] = off
                    g["dof_rc"] = ([gi, gi, gi, off + lo, off + hi, off + lo, off + lo, off + hi, off + hi, off + ii],
                                   [gi, off + lo, off + hi, gi, gi, off + lo, off + hi, off + lo, off + hi, off + jj])
                rows += g["dof_rc"][0]
                cols += g["dof_rc"][1]
                vals += [kc, -kc * w0, -kc * w1, -kc * w0, -kc * w1, kc * w0 * w0, kc * w0 * w1, kc * w0 * w1,
                         kc * w1 * w1, f.S.ravel()]
                couple.append(("dofs", gi, kc, lo, hi, wt, off))
                continue
            if "W" not in g:
                PX = (1 - wt)[:, None] * f.X[lo] + wt[:, None] * f.X[hi]          # phi X, (m, n_s)
                W = (1 - wt)[None, :] * PX[:, lo] + wt[None, :] * PX[:, hi]       # phi X phi^T
                g["W"] = 0.5 * (W + W.T)
                rr, cc = np.meshgrid(g["u"], g["u"], indexing="ij")
                g["rc"] = (rr.ravel(), cc.ravel())
            u, ui = g["u"], g["ui"]
            act = np.nonzero(kc > 0)[0]                       # a contact of zero conductance carries nothing
            Hg = np.zeros((u.size, u.size))
            H = None
            if act.size:
                W = g["W"] if act.size == gi.size else g["W"][np.ix_(act, act)]
                sq = np.sqrt(kc[act])
                Mx = cho_factor(np.eye(act.size) + sq[:, None] * W * sq[None, :], lower=True, check_finite=False)
                SG = np.zeros((act.size, u.size))             # K_c^1/2 G on those grains
                SG[np.arange(act.size), ui[act]] = sq
                Z = solve_triangular(Mx[0], SG, lower=True, check_finite=False)
                Hg = Z.T @ Z                                  # G^T H G = (L^-1 K_c^1/2 G)^T (L^-1 K_c^1/2 G)
                H = _ContactMap(sq, Mx)
            rows.append(g["rc"][0])
            cols.append(g["rc"][1])
            vals.append(Hg.ravel())
            couple.append(("contacts", gi[act], H, lo[act], hi[act], wt[act], u, ui[act]))
        li, lj, lk = links.i, links.j, links.k                # the network Laplacian, entry by entry
        ar = np.arange(ng)
        # the entries' rows and columns are those of the last step when it had the same link
        # and geometry arrays (the sub-steps of one interval): kept, with those arrays (so that
        # their ids stay theirs), and handed to _assemble as the same objects
        parts = (li, lj, *rows, *cols)
        last = getattr(self, "_rc", None)
        if last is None or len(last[0]) != len(parts) or any(a is not b for a, b in zip(last[0], parts)):
            last = self._rc = (parts, np.concatenate([li, lj, li, lj, ar] + rows), np.concatenate([lj, li, li, lj, ar] + cols))
        return {"rows": last[1], "cols": last[2],
                "vals": np.concatenate([-lk, -lk, lk, lk, self.C / dt] + vals),
                "n": n_tot, "couple": couple}

    def _advance(self, fac, dt, plan, solve, T_g, T_rocks, source, rock_sources):
        """Solve one planned step from (T_g, T_rocks): grains (and coupled interface dofs), then each rock."""
        ng = self.ng
        rhs_g = self.C / dt * T_g
        if source is not None:
            rhs_g = rhs_g + source
        rhs_extra, b_r, ycs = [], [], []
        for r_i, (r, f, c) in enumerate(zip(self.rocks, fac, plan["couple"])):
            b = r.M / dt * T_rocks[r_i] + f.far_rhs
            if rock_sources is not None and rock_sources[r_i] is not None:
                xs, ps = rock_sources[r_i]
                if len(xs):
                    b = b + _spread(*edge_weights(r, xs), ps, b.size)
            b_r.append(b)
            yc = None
            if c is not None:
                y = f.lu.solve(b)                             # the rock alone
                if c[0] == "dofs":
                    rhs_extra.append(f.S @ y[f.s])
                else:
                    _, gi, H, lo, hi, wt, u, ui = c
                    ys = y[f.s]
                    yc = (1 - wt) * ys[lo] + wt * ys[hi]      # contact-point temperatures of the rock alone
                    if H is not None:
                        rhs_g[u] += np.bincount(ui, weights=H @ yc, minlength=u.size)
            ycs.append(yc)
        X = solve(np.concatenate([rhs_g] + rhs_extra)) if plan["n"] else np.zeros(0)
        T_g_new = X[:ng]
        T_r_new = []
        for r_i, (r, f, c) in enumerate(zip(self.rocks, fac, plan["couple"])):
            b = b_r[r_i]
            if c is not None:
                b = b.copy()
                if c[0] == "dofs":
                    _, gi, kc, lo, hi, wt, off = c
                    Xs = X[off: off + f.s.size]
                    Q = kc * (T_g_new[gi] - ((1 - wt) * Xs[lo] + wt * Xs[hi]))
                    b[f.s] += _spread(lo, hi, wt, Q, f.s.size)
                elif c[2] is not None:
                    _, gi, H, lo, hi, wt, u, ui = c
                    Q = H @ (T_g_new[gi] - ycs[r_i])          # W through each contact, into the rock
                    b[f.s] += _spread(lo, hi, wt, Q, f.s.size)
            T = f.lu.solve(b)
            for _ in range(self.rock_sweeps):                 # the rock's residual is its energy error
                T += f.lu.solve(b - f.R0 @ T)
            T_r_new.append(T)
        far = [float(np.sum(r.K @ T) + np.sum(r.K_far @ np.full(r.n_far, r.t_far))) for r, T in zip(self.rocks, T_r_new)]
        energy = {"grains_J": float(np.sum(self.C * T_g_new)),
                  "rocks_J": [float(np.sum(r.M * T)) for r, T in zip(self.rocks, T_r_new)],
                  "far_out_J": [dt * f for f in far]}
        return T_g_new, T_r_new, energy

class MonolithicStep:
    """The former CoupledStep: grains + the two rocks (lower, upper) assembled into one sparse
    system and factorised (LU) at every step.  Kept as the reference of the tests (CoupledStep
    gives its answer to round-off) and the "before" of bench-rock."""

    def __init__(self, capacity: np.ndarray, lower: RockOperators, upper: RockOperators | None = None):
        self.C = np.asarray(capacity, float)
        self.rocks = [r for r in (lower, upper) if r is not None]
        self.ng = self.C.size
        self.sizes = [self.ng] + [r.K.shape[0] for r in self.rocks]
        self.offsets = np.cumsum([0] + self.sizes)

    def step(self, T_g, T_rocks, dt, links: Links, k_c, contacts, source=None, rock_sources=None):
        """One step, the arguments and the answer of CoupledStep.step."""
        A, rhs = self.system(T_g, T_rocks, dt, links, k_c, contacts, source, rock_sources)
        X = solve_refined(A.tocsc(), rhs)
        T_g_new = X[: self.ng]
        T_r_new = [X[self.offsets[i + 1]: self.offsets[i + 2]] for i in range(len(self.rocks))]
        # heat leaving each rock through its far boundary: the net conduction of the free
        # rows into the far dofs (K has zero row sums, so this is what the far rows receive)
        far = [float(np.sum(r.K @ T) + np.sum(r.K_far @ np.full(r.n_far, r.t_far))) for r, T in zip(self.rocks, T_r_new)]
        energy = {"grains_J": float(np.sum(self.C * T_g_new)),
                  "rocks_J": [float(np.sum(r.M * T)) for r, T in zip(self.rocks, T_r_new)],
                  "far_out_J": [dt * f for f in far]}
        return T_g_new, T_r_new, energy

    def steps(self, T_g, T_rocks, dt, subs: list) -> list:
        """CoupledStep.steps: the steps in turn."""
        out = []
        for s in subs:
            T_g, T_rocks, e = self.step(T_g, T_rocks, dt, s["links"], s["k_c"], s["contacts"], s.get("source"),
                                        s.get("rock_sources"))
            out.append((T_g, T_rocks, e))
        return out

    def system(self, T_g, T_rocks, dt, links: Links, k_c, contacts, source=None, rock_sources=None):
        """The monolithic matrix and right-hand side of one step (unknowns: grains, then each
        rock's free dofs)."""
        n = self.offsets[-1]
        blocks_diag = [self.C / dt] + [r.M / dt for r in self.rocks]
        A = sp.diags(np.concatenate(blocks_diag)).tocsr()
        A = A + sp.block_diag([laplacian(links, self.ng)] + [r.K for r in self.rocks], format="csr")
        rhs = np.concatenate([self.C / dt * T_g] + [r.M / dt * T for r, T in zip(self.rocks, T_rocks)])
        if source is not None:
            rhs[: self.ng] += source
        for r_i, (r, cont) in enumerate(zip(self.rocks, contacts)):
            off = self.offsets[r_i + 1]
            rhs[off: off + r.K.shape[0]] -= r.K_far @ np.full(r.n_far, r.t_far)
            if rock_sources is not None and rock_sources[r_i] is not None:
                xs, ps = rock_sources[r_i]
                if len(xs):
                    rhs[off: off + r.K.shape[0]] += surface_interpolation(r, xs).T @ np.asarray(ps, float)
            gi, xc = np.asarray(cont[0], dtype=np.int64), cont[1]
            if gi.size == 0:
                continue
            kc = np.broadcast_to(np.asarray(cont[2] if len(cont) > 2 else k_c, float), gi.shape)
            phi = surface_interpolation(r, xc)                      # (m, n_r)
            G = sp.csr_matrix((kc, (np.arange(gi.size), gi)), shape=(gi.size, self.ng))
            # k_c (T_g[gi] - phi T_r) for each contact
            Bg = sp.diags(np.bincount(gi, weights=kc, minlength=self.ng))   # sum of k_c per grain
            Bgr = -(G.T @ phi)                                      # -k_c e_i phi^T
            Br = phi.T @ sp.diags(kc) @ phi
            Z = [[Bg, Bgr], [Bgr.T, Br]]
            idx = np.r_[np.arange(self.ng), off + np.arange(r.K.shape[0])]
            blk = sp.bmat(Z, format="coo")
            A = A + sp.csr_matrix((blk.data, (idx[blk.row], idx[blk.col])), shape=(n, n))
        return A.tocsr(), rhs


def surface_dofs(ops: RockOperators) -> np.ndarray:
    """Free dofs on the interface y = 0 (every dof of a chain's surface node)."""
    return np.nonzero(np.abs(ops.coords[:, 1]) <= 1e-12 * ops.depth)[0]


class RockStep:
    """One rock alone, stepped exactly as CoupledStep steps its rock block (backward Euler,
    matrix M/dt + K of the lumped operators, far dofs eliminated, surface heat shared by the
    P1 basis values), with the matrix factorised once: the bare rock solve of the
    verification (fem/verify.py) and of bench-rock.  ``t_surface``: hold the interface dofs
    at that temperature (they are eliminated) instead of a surface power."""

    def __init__(self, ops: RockOperators, dt: float, t_surface: float | None = None):
        self.ops, self.dt, self.t_surface = ops, float(dt), t_surface
        n = ops.K.shape[0]
        A = (sp.diags(ops.M / self.dt) + ops.K).tocsr()
        fixed = surface_dofs(ops) if t_surface is not None else np.zeros(0, np.int64)
        mask = np.ones(n, bool)
        mask[fixed] = False
        self.fixed, self.free = fixed, np.nonzero(mask)[0]
        self.A = A
        self.A_ff = A[self.free][:, self.free].tocsc()
        self.A_fs = A[self.free][:, self.fixed].tocsr()
        self.lu = SPDFactor(self.A_ff)
        self.far_rhs = -(ops.K_far @ np.full(ops.n_far, ops.t_far))

    def load(self, surface_power) -> np.ndarray:
        """The right-hand side vector (W per free dof) of ``surface_power = (x, W)``."""
        xs, ps = surface_power
        return surface_interpolation(self.ops, xs).T @ np.asarray(ps, float)

    def step(self, T: np.ndarray, surface_power=None, load: np.ndarray | None = None) -> np.ndarray:
        """T at the end of one step from T; ``surface_power = (x, W)`` heats the surface at
        the points x (rock frame) like CoupledStep's ``rock_sources``; or ``load``, that
        vector computed once (``self.load``)."""
        rhs = self.ops.M / self.dt * T + self.far_rhs
        if load is not None:
            rhs = rhs + load
        if surface_power is not None and len(surface_power[0]):
            xs, ps = surface_power
            rhs = rhs + surface_interpolation(self.ops, xs).T @ np.asarray(ps, float)
        out = np.array(T, float, copy=True)
        if self.fixed.size:
            out[self.fixed] = self.t_surface
            rhs_f = rhs[self.free] - self.A_fs @ out[self.fixed]
        else:
            rhs_f = rhs
        out[self.free] = self.lu.solve(rhs_f)
        return out


def uniform_surface_power(ops: RockOperators, flux: float) -> tuple[np.ndarray, np.ndarray]:
    """A uniform flux (W/m2 into the rock) as surface power points (x, W): two Gauss points per
    interface edge, each with half the edge's power, so that the P1 load is exact."""
    x_lo, x_hi = ops.edges[0], ops.edges[1]
    h = x_hi - x_lo
    g = 0.5 / np.sqrt(3.0)
    xs = np.concatenate([x_lo + (0.5 - g) * h, x_lo + (0.5 + g) * h])
    return xs, np.concatenate([0.5 * flux * h, 0.5 * flux * h])
