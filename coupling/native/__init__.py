"""The project's compiled helpers, loaded with ctypes: the sparse Cholesky of the network
passes (sparse_cholesky.c, built by ``make setup`` into build/libgouge_sparse.so; the
environment variable GOUGE_SPARSE_LIB names another build)."""
from __future__ import annotations

import ctypes
import threading
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
LIBRARY = ROOT / "build" / "libgouge_sparse.so"
_lib = None
_error = None


def library_path() -> Path:
    return Path(os.environ.get("GOUGE_SPARSE_LIB", LIBRARY))


def _load():
    global _lib, _error
    if _lib is not None or _error is not None:
        return _lib
    path = library_path()
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as e:
        _error = f"{path}: {e} (make setup builds it)"
        return None
    try:
        _declare(lib)
    except AttributeError as e:                   # an older build, without a function of this version
        _error = f"{path}: {e} (an older build: make setup rebuilds it)"
        return None
    _lib = lib
    return lib


def _declare(lib):
    """The argument and result types of the library's functions (AttributeError when one is
    missing)."""
    vp, ip, dp = ctypes.c_void_p, np.ctypeslib.ndpointer(np.int32, flags="C"), np.ctypeslib.ndpointer(float, flags="C")
    lib.gm_chol_analyse.restype = vp
    lib.gm_chol_analyse.argtypes = [ctypes.c_int, ip, ip]
    lib.gm_chol_solve_with.restype = None
    lib.gm_chol_solve_with.argtypes = [vp, dp, dp]
    pp = ctypes.POINTER(ctypes.c_void_p)
    lib.gm_chol_factor_batch.restype = ctypes.c_int
    lib.gm_chol_factor_batch.argtypes = [vp, ip, ip, ctypes.c_int, pp, pp, dp,
                                         np.ctypeslib.ndpointer(np.int32, flags="C"), ctypes.c_int]
    lib.gm_chol_batch_work.restype = ctypes.c_long
    lib.gm_chol_batch_work.argtypes = [vp]
    lib.gm_chol_flops.restype = ctypes.c_double
    lib.gm_chol_flops.argtypes = [vp]
    lib.gm_coo_to_csr.restype = ctypes.c_long
    lib.gm_coo_to_csr.argtypes = [ctypes.c_int, ctypes.c_long, ip, ip, ctypes.c_void_p, ctypes.c_void_p, ip, ip, dp, dp]
    lib.gm_chol_solve_many.restype = ctypes.c_int
    lib.gm_chol_solve_many.argtypes = [vp, dp, dp, ctypes.c_int]
    lib.gm_coo_slots.restype = ctypes.c_int
    lib.gm_coo_slots.argtypes = [ctypes.c_long, ip, ip, ip, ip, np.ctypeslib.ndpointer(np.int64, flags="C")]
    lib.gm_chol_nnz.restype = ctypes.c_long
    lib.gm_chol_nnz.argtypes = [vp]
    lib.gm_chol_free.restype = None
    lib.gm_chol_free.argtypes = [vp]


def default_threads() -> int:
    """Threads of the native factorisations: GOUGE_THREADS (default 1: stages already run
    side by side under make -j; set it to the free cores when one pass runs alone)."""
    raw = os.environ.get("GOUGE_THREADS", "1")
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(f"GOUGE_THREADS={raw!r}: expected a whole number of threads >= 1") from None
    if value < 1:
        raise ValueError(f"GOUGE_THREADS={raw!r}: expected a whole number of threads >= 1")
    return value


# One work buffer for every factorisation of the process (the C side keeps it zero): a new
# pattern (each network sample has its own) then costs no fresh zeroed pages, whose faults
# cost as much as its factorisations.  The lock keeps two Python threads from sharing it.
_WORK = [np.zeros(0)]
_WORK_LOCK = threading.Lock()


def _shared_work(need: int) -> np.ndarray:
    if _WORK[0].size < need:
        _WORK[0] = np.zeros(int(1.25 * need))
    return _WORK[0]


def available() -> bool:
    return _load() is not None


def why_unavailable() -> str | None:
    _load()
    return _error


def coo_to_csr(n: int, rows, cols, a=None, b=None):
    """Compressed rows of the n x n matrix with entries (rows[k], cols[k]) and up to two value
    arrays: (indptr, indices, a, b), columns sorted within rows, duplicates summed (a, b are
    zeros where not given)."""
    lib = _load()
    if lib is None:
        raise RuntimeError(f"the native library is not built: {_error}")
    rows = np.ascontiguousarray(rows, dtype=np.int32)
    cols = np.ascontiguousarray(cols, dtype=np.int32)
    m = rows.size
    if cols.size != m:
        raise ValueError("coo_to_csr: rows and cols differ in length")
    vals = [None if v is None else np.ascontiguousarray(v, dtype=float) for v in (a, b)]
    if any(v is not None and v.size != m for v in vals):
        raise ValueError("coo_to_csr: a value array differs in length from rows")
    indptr = np.empty(n + 1, np.int32)
    indices = np.empty(max(m, 1), np.int32)
    xa, xb = np.empty(max(m, 1)), np.empty(max(m, 1))
    nnz = lib.gm_coo_to_csr(int(n), m, rows, cols, None if vals[0] is None else vals[0].ctypes.data,
                            None if vals[1] is None else vals[1].ctypes.data, indptr, indices, xa, xb)
    if nnz < 0:
        raise ValueError(f"coo_to_csr: an index outside [0, {n})")
    return indptr, indices[:nnz], xa[:nnz], xb[:nnz]          # views: no copy (the rest is little)


def coo_slots(indptr, indices, rows, cols) -> np.ndarray:
    """The position in ``indices`` (a compressed-row pattern with sorted columns, as
    ``coo_to_csr`` makes it) of each entry (rows[k], cols[k]); ValueError if one is missing."""
    lib = _load()
    if lib is None:
        raise RuntimeError(f"the native library is not built: {_error}")
    rows = np.ascontiguousarray(rows, dtype=np.int32)
    cols = np.ascontiguousarray(cols, dtype=np.int32)
    indptr = np.ascontiguousarray(indptr, dtype=np.int32)
    indices = np.ascontiguousarray(indices, dtype=np.int32)
    if cols.size != rows.size:
        raise ValueError("coo_slots: rows and cols differ in length")
    if rows.size and (rows.min() < 0 or rows.max() >= indptr.size - 1):
        raise ValueError(f"coo_slots: a row outside [0, {indptr.size - 1})")
    slot = np.empty(rows.size, np.int64)
    if lib.gm_coo_slots(rows.size, rows, cols, indptr, indices, slot) != 0:
        raise ValueError("coo_slots: an entry is not in the pattern")
    return slot


class Cholesky:
    """L L^T of a symmetric positive-definite matrix on a fixed pattern (CSR of the full
    matrix, sorted columns, the diagonal present), factorised in the order given: the
    analysis in the constructor; ``factor_many`` (several value sets at once, the factors
    returned for ``solve_with``) or ``factor`` and ``solve`` (one kept factor)."""

    def __init__(self, indptr, indices):
        lib = _load()
        if lib is None:
            raise RuntimeError(f"the native Cholesky is not built: {_error}")
        self._lib = lib
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int32)
        self.indices = np.ascontiguousarray(indices, dtype=np.int32)
        self.n = self.indptr.size - 1
        self._h = lib.gm_chol_analyse(self.n, self.indptr, self.indices)
        if not self._h:
            raise ValueError("native Cholesky: a row without its diagonal entry, or out of memory")
        self.nnz_factor = int(lib.gm_chol_nnz(self._h))

    def factor(self, values):
        """One factorisation, kept for ``solve``."""
        self._factor, = self.factor_many([values])

    def solve(self, b) -> np.ndarray:
        """(L L^T)^-1 b with the factor of the last ``factor``."""
        return self.solve_with(self._factor, b)

    def factor_many(self, values: list, factors: list | None = None, threads: int = 1) -> list:
        """Factorisations of several value sets on this pattern, four at a time in one sweep
        (interleaved: vector lanes), on up to ``threads`` threads: a list of factors (arrays of ``nnz_factor`` values) for ``solve_with``.  ``factors``:
        arrays to write into (as many as ``values``), else new ones."""
        count = len(values)
        vals = [np.ascontiguousarray(v, dtype=float) for v in values]
        for v in vals:
            if v.size != self.indices.size:
                raise ValueError(f"native Cholesky: {v.size} values for a pattern of {self.indices.size}")
        if factors is None:
            factors = [np.empty(self.nnz_factor) for _ in range(count)]
        threads = max(1, min(int(threads), count))
        need = threads * int(self._lib.gm_chol_batch_work(self._h))
        ptrs = lambda arrs: (ctypes.c_void_p * count)(*[a.ctypes.data for a in arrs])      # noqa: E731
        status = np.zeros(count, np.int32)
        with _WORK_LOCK:
            work = _shared_work(need)
            bad = self._lib.gm_chol_factor_batch(self._h, self.indptr, self.indices, count, ptrs(vals),
                                                 ptrs(factors), work, status, threads)
        if bad:
            m = int(np.nonzero(status)[0][0])
            raise np.linalg.LinAlgError(f"native Cholesky: matrix {m} is not positive definite "
                                        f"(pivot of row {status[m] - 1} <= 0)")
        return factors

    def solve_with(self, factor: np.ndarray, b) -> np.ndarray:
        """(L L^T)^-1 b with a factor of ``factor_many``."""
        x = np.array(b, dtype=float, copy=True, order="C")
        if x.size != self.n or factor.size != self.nnz_factor:
            raise ValueError("native Cholesky: sizes do not match the pattern")
        self._lib.gm_chol_solve_with(self._h, factor, x)
        return x

    def solve_many_with(self, factor: np.ndarray, B) -> np.ndarray:
        """(L L^T)^-1 B for the columns of B (n x k) at once, with a factor of ``factor_many``:
        the factor read once for all of them, each column the answer of ``solve_with`` to the
        last bit."""
        X = np.array(B, dtype=float, copy=True, order="C")
        if X.ndim != 2 or X.shape[0] != self.n or factor.size != self.nnz_factor:
            raise ValueError("native Cholesky: sizes do not match the pattern")
        if X.shape[1] and self._lib.gm_chol_solve_many(self._h, factor, X, X.shape[1]) != 0:
            raise MemoryError(f"native Cholesky: no memory for {X.shape[1]} right-hand sides of {self.n}")
        return X

    def flops(self) -> float:
        """Multiply-adds of one numeric factorisation."""
        return float(self._lib.gm_chol_flops(self._h))

    def close(self):
        if self._h:
            self._lib.gm_chol_free(self._h)
            self._h = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
