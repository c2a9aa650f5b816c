"""Mechanics of a sheared gouge from its store: friction, dilation, profiles, shear band.

Pure functions of arrays (SI units), each testable against hand-built inputs.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import Voronoi


def moving_average(x: np.ndarray, y: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average of y over a window of width ``window`` in x (x increasing).

    Near the ends the window shrinks symmetrically (half-width = distance to the end),
    so the average stays centred and the end values are the raw ones.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if window <= 0 or x.size < 2:
        return y.copy()
    c = np.concatenate([[0.0], np.cumsum(y)])
    half = np.minimum(window / 2, np.minimum(x - x[0], x[-1] - x))
    eps = 1e-9 * (x[-1] - x[0])          # rounding must not make a window lopsided
    lo = np.searchsorted(x, x - half - eps, side="left")
    hi = np.searchsorted(x, x + half + eps, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


def friction_stats(slip: np.ndarray, mu: np.ndarray, *, window: float, plateau_from: float) -> dict:
    """Peak, slip weakening and steady plateau of a friction series.

    mu_peak is the maximum of the moving average (the raw maximum is a single spike);
    mu_steady and mu_steady_std are the mean and standard deviation of the raw series
    for slip >= plateau_from; the weakening distance is the slip from the peak to the
    first point after it where the moving average falls to mu_steady + std.
    """
    ma = moving_average(slip, mu, window)
    plateau = slip >= plateau_from
    if not plateau.any():
        raise ValueError(f"no data at slip >= plateau_from = {plateau_from}")
    steady = float(np.mean(mu[plateau]))
    std = float(np.std(mu[plateau]))
    k = int(np.argmax(ma))
    after = np.nonzero(ma[k:] <= steady + std)[0]
    weak = float(slip[k + after[0]] - slip[k]) if after.size else float("nan")
    return {"mu_peak": float(ma[k]), "slip_at_peak_m": float(slip[k]), "mu_steady": steady,
            "mu_steady_std": std, "mu_steady_std_of_moving_average": float(np.std(ma[plateau])),
            "weakening_distance_m": weak, "moving_average": ma}


def disc_area_below(yc: np.ndarray, r: np.ndarray, y: float | np.ndarray) -> np.ndarray:
    """Exact area of discs (centre height yc, radius r) below the line at height y."""
    h = np.clip((np.asarray(y) - yc) / r, -1.0, 1.0)     # signed distance in radii
    return r * r * (np.arccos(-h) + h * np.sqrt(1.0 - h * h))


def solid_fraction_profile(yc, r, edges, length) -> np.ndarray:
    """Area fraction of discs in each horizontal slice [edges[i], edges[i+1]] of width L."""
    below = np.array([disc_area_below(yc, r, e).sum() for e in edges])
    return np.diff(below) / (np.diff(edges) * length)


def slice_mean(y, values, weights, edges) -> np.ndarray:
    """Weighted mean of ``values`` over the grains whose centre is in each slice (NaN if empty)."""
    idx = np.searchsorted(edges, y, side="right") - 1
    ok = (idx >= 0) & (idx < edges.size - 1)
    n = edges.size - 1
    wsum = np.bincount(idx[ok], weights=weights[ok], minlength=n)
    vsum = np.bincount(idx[ok], weights=(weights * values)[ok], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(wsum > 0, vsum / wsum, np.nan)


def shear_rate(centres: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """d<vx>/dy by second-order differences on the slice centres."""
    return np.gradient(vx, centres)


def shear_band(centres: np.ndarray, rate: np.ndarray, fraction: float) -> dict:
    """Locus and width of the active band: the contiguous run of slices around the
    maximum of |rate| where |rate| >= fraction * max.  Locus = rate-weighted centre."""
    a = np.abs(np.nan_to_num(rate))
    k = int(np.argmax(a))
    thr = fraction * a[k]
    lo = k
    while lo > 0 and a[lo - 1] >= thr:
        lo -= 1
    hi = k
    while hi < a.size - 1 and a[hi + 1] >= thr:
        hi += 1
    dy = np.gradient(centres)
    sel = slice(lo, hi + 1)
    return {"locus_m": float(np.sum(centres[sel] * a[sel]) / np.sum(a[sel])),
            "width_m": float(np.sum(dy[sel])), "rate_mean_per_s": float(np.mean(a[sel])),
            "slices": (lo, hi)}


def inertial_number(rate: float, d: float, density: float, pressure: float) -> float:
    """I = gamma_dot d sqrt(rho / P) (GDR MiDi 2004)."""
    return float(rate * d * np.sqrt(density / pressure))


def local_solid_fraction(x, y, r, length, mask=None) -> np.ndarray:
    """Per grain: its disc area over the area of its Voronoi cell, periodic in x.

    Cells that are unbounded (grains on the open edges) get NaN.  ``mask`` selects the
    points that count as cell owners (all atoms, including walls, shape the cells).
    """
    n = x.size
    pts = np.concatenate([np.c_[x, y], np.c_[x - length, y], np.c_[x + length, y]])
    vor = Voronoi(pts)
    out = np.full(n, np.nan)
    for i in range(n) if mask is None else np.nonzero(mask)[0]:
        reg = vor.regions[vor.point_region[i]]
        if not reg or -1 in reg:
            continue
        v = vor.vertices[reg]
        area = 0.5 * abs(np.dot(v[:, 0], np.roll(v[:, 1], 1)) - np.dot(v[:, 1], np.roll(v[:, 0], 1)))
        out[i] = np.pi * r[i] ** 2 / area
    return out


def dilation(y_top: np.ndarray) -> np.ndarray:
    """Height of the upper wall relative to its start."""
    return y_top - y_top[0]
