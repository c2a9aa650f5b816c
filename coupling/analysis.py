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


def solid_fraction_profile(yc, r, edges, length, weights=None) -> np.ndarray:
    """Area fraction of discs in each horizontal slice [edges[i], edges[i+1]] of width L
    (``weights``: a factor per disc on its area, e.g. the melt spheres' share of their
    grain's area)."""
    w = 1.0 if weights is None else np.asarray(weights, dtype=float)
    below = np.array([(w * disc_area_below(yc, r, e)).sum() for e in edges])
    return np.diff(below) / (np.diff(edges) * length)


def triangle_area_profile(x, y, triangles, weights, edges, length) -> np.ndarray:
    """Area fraction of triangles (vertex rows into x, y; periodic in x of ``length``) in
    each horizontal slice, each triangle's area (times its weight) counted in the slice of
    its centroid."""
    t = np.asarray(triangles)
    xa, ya = x[t[:, 0]], y[t[:, 0]]
    e1x, e1y = x[t[:, 1]] - xa, y[t[:, 1]] - ya
    e2x, e2y = x[t[:, 2]] - xa, y[t[:, 2]] - ya
    e1x -= length * np.round(e1x / length)
    e2x -= length * np.round(e2x / length)
    area = 0.5 * np.abs(e1x * e2y - e2x * e1y) * weights
    yc = ya + (e1y + e2y) / 3.0
    idx = np.searchsorted(edges, yc, side="right") - 1
    ok = (idx >= 0) & (idx < edges.size - 1)
    return np.bincount(idx[ok], weights=area[ok], minlength=edges.size - 1) / (np.diff(edges) * length)


def slice_mean(y, values, weights, edges) -> np.ndarray:
    """Weighted mean of ``values`` over the grains whose centre is in each slice (NaN if empty)."""
    idx = np.searchsorted(edges, y, side="right") - 1
    ok = (idx >= 0) & (idx < edges.size - 1)
    n = edges.size - 1
    wsum = np.bincount(idx[ok], weights=weights[ok], minlength=n)
    vsum = np.bincount(idx[ok], weights=(weights * values)[ok], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(wsum > 0, vsum / wsum, np.nan)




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


def coordination(id1: np.ndarray, id2: np.ndarray, n_grains: int) -> float:
    """Mean coordination number 2 N_pairs / N_grains of one sample's grain-grain contacts
    (``id1``, ``id2``: the two grains' ids of each contact; walls left out, rattlers counted).
    A pair counts once: two clumps touching at two places are one neighbour each."""
    a, b = np.minimum(id1, id2).astype(np.int64), np.maximum(id1, id2).astype(np.int64)
    span = int(b.max()) + 1 if b.size else 1
    return 2.0 * np.unique(a * span + b).size / n_grains


# -- profiles bounded by the walls, and the accommodation zone (issue 8) ------------------
#
# Every profile is on horizontal slices of width ``analysis.slice_thickness_d50`` x d50
# (``edges``); the gouge of a sample is the height between the walls' surfaces, the mean
# centre height of each wall's atoms moved by their mean radius towards the gouge
# (``y_bot`` up, ``y_top`` down).  A slice belongs to the gouge of a sample when its centre
# lies strictly between the two surfaces; the others are NaN in every profile (no value is
# extrapolated past a wall's surface, and no colour scale sees one).


def in_gouge(centres: np.ndarray, y_bot, y_top) -> np.ndarray:
    """Mask of the slices whose centre is strictly between the walls' surfaces.

    ``y_bot``, ``y_top`` scalars give a mask of shape (slices,); arrays of shape
    (samples,) give (samples, slices)."""
    c = np.asarray(centres, float)
    return (c > np.asarray(y_bot, float)[..., None]) & (c < np.asarray(y_top, float)[..., None])


def shear_rate(centres: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """d<vx>/dy on the slice centres, for a profile that may hold NaN slices (outside the
    gouge, or empty).

    Each contiguous run of finite slices is differentiated on its own (second-order
    centred differences inside, one-sided at its ends), so no value is made up across a
    NaN: a run of a single slice has NaN rate, as have the NaN slices."""
    c = np.asarray(centres, float)
    v = np.asarray(vx, float)
    out = np.full(v.shape, np.nan)
    ok = np.isfinite(v)
    k = 0
    while k < v.size:
        if not ok[k]:
            k += 1
            continue
        e = k
        while e + 1 < v.size and ok[e + 1]:
            e += 1
        if e > k:
            out[k:e + 1] = np.gradient(v[k:e + 1], c[k:e + 1])
        k = e + 1
    return out


def displacement_velocity_profiles(xu: np.ndarray, y: np.ndarray, weights: np.ndarray, times: np.ndarray,
                                   edges: np.ndarray, y_bot: np.ndarray, y_top: np.ndarray) -> np.ndarray:
    """Horizontal velocity profile of each interval between consecutive samples, from the
    grains' displacements: grain i moves (xu[k] - xu[k-1]) / (t[k] - t[k-1]) over interval k
    (k = 1 .. samples-1), counted in the slice of its mean height (y[k-1] + y[k]) / 2 and
    averaged with ``weights`` (the masses).  Unlike the dump velocities (one instant, with
    the grains' rattling), this is the mean flow over the interval.  Slices outside the
    gouge of the interval (its mean surfaces) are NaN.  Returns (samples-1, slices)."""
    xu, y = np.asarray(xu, float), np.asarray(y, float)
    n = xu.shape[0]
    centres = 0.5 * (edges[1:] + edges[:-1])
    out = np.full((max(n - 1, 0), edges.size - 1), np.nan)
    for k in range(1, n):
        v = (xu[k] - xu[k - 1]) / (times[k] - times[k - 1])
        prof = slice_mean(0.5 * (y[k] + y[k - 1]), v, weights, edges)
        inside = in_gouge(centres, 0.5 * (y_bot[k] + y_bot[k - 1]), 0.5 * (y_top[k] + y_top[k - 1]))
        out[k - 1] = np.where(inside, prof, np.nan)
    return out


def accommodation_zone(centres: np.ndarray, vx: np.ndarray, v_wall: float, y_bot: float, y_top: float,
                       lo: float = 0.05, hi: float = 0.95) -> dict:
    """Thickness over which a (plateau-averaged) velocity profile goes from ``lo`` V to
    ``hi`` V: the accommodation zone of the reference study.

    The profile is the finite slices of the gouge (centres strictly between the walls'
    surfaces y_bot < y_top) closed by the walls themselves: vx = 0 at the lower surface,
    vx = V at the upper one.  The zone starts where the profile first reaches lo V coming
    up from the lower wall and ends where it last is at hi V coming down from the upper
    wall (linear interpolation between slice centres), so that all the accommodation is in
    it even for a profile that is not monotonic.  Returns lo_m, hi_m (heights) and width_m.
    """
    c = np.asarray(centres, float)
    u = np.asarray(vx, float) / v_wall
    sel = np.isfinite(u) & (c > y_bot) & (c < y_top)
    yy = np.concatenate([[y_bot], c[sel], [y_top]])
    uu = np.concatenate([[0.0], u[sel], [1.0]])
    i = int(np.argmax(uu >= lo))                        # first point at or above lo (i >= 1)
    y_lo = yy[i - 1] + (lo - uu[i - 1]) * (yy[i] - yy[i - 1]) / (uu[i] - uu[i - 1])
    j = int(np.nonzero(uu <= hi)[0][-1])                 # last point at or below hi (j <= n-2)
    y_hi = yy[j] + (hi - uu[j]) * (yy[j + 1] - yy[j]) / (uu[j + 1] - uu[j])
    return {"lo_m": float(y_lo), "hi_m": float(y_hi), "width_m": float(y_hi - y_lo)}


def instantaneous_bands(rates: np.ndarray, widths: np.ndarray, fraction: float = 0.5) -> dict:
    """Per profile (rows of ``rates``, e.g. the displacement-based shear rate of each
    interval between samples): the peak |rate| and the band width, the summed width
    (``widths``: of each slice) of the slices where |rate| >= ``fraction`` x that profile's
    peak (the band need not be one run of slices).  NaN slices do not count; a profile
    with no finite slice gives NaN.  Returns arrays ``peak_per_s`` and ``width_m``."""
    a = np.abs(np.atleast_2d(np.asarray(rates, float)))
    w = np.asarray(widths, float)
    finite = np.isfinite(a).any(axis=1)
    peak = np.full(a.shape[0], np.nan)
    width = np.full(a.shape[0], np.nan)
    for k in np.nonzero(finite)[0]:
        peak[k] = np.nanmax(a[k])
        with np.errstate(invalid="ignore"):
            width[k] = float(np.sum(w[a[k] >= fraction * peak[k]]))
    return {"peak_per_s": peak, "width_m": width}


def undeformed_fraction(y: np.ndarray, disp: np.ndarray, weights: np.ndarray, edges: np.ndarray,
                        y_bot: float, y_top: float, slip: float, threshold: float = 0.05) -> float:
    """Part of the gouge thickness whose grains moved less than ``threshold`` x ``slip``
    relative to the lower wall.

    ``disp``: each grain's x displacement relative to the lower wall over the run,
    ``y`` its height at the end; per slice, the ``weights``-mean of disp; a slice whose
    mean |displacement| is below threshold x slip counts with its width inside the gouge
    [y_bot, y_top] (a slice cut by a surface counts its part inside).  Returns the summed
    width of those slices over y_top - y_bot (empty slices count as deformed)."""
    d = slice_mean(np.asarray(y, float), np.asarray(disp, float), np.asarray(weights, float), edges)
    inner = np.clip(np.minimum(edges[1:], y_top) - np.maximum(edges[:-1], y_bot), 0.0, None)
    with np.errstate(invalid="ignore"):
        still = np.isfinite(d) & (np.abs(d) < threshold * abs(slip))
    return float(np.sum(inner[still]) / (y_top - y_bot))


def layer_shear_rate(xu: np.ndarray, y: np.ndarray, mass: np.ndarray, times: np.ndarray,
                     members: np.ndarray, intervals: np.ndarray) -> np.ndarray:
    """Shear rate d v_x / d y of a set of grains (``members``, e.g. the molten layer) in each
    interval between two samples: the mass-weighted least-squares slope of their velocities
    (displacement over the interval, so that no vibration enters) against their height (the
    mean of the interval's two).  ``xu``, ``y``: (samples, grains) unwrapped x and y;
    returns one rate per selected interval (``intervals``: boolean over samples - 1)."""
    out = []
    for k in np.nonzero(intervals)[0]:
        v = (xu[k + 1, members] - xu[k, members]) / (times[k + 1] - times[k])
        h = 0.5 * (y[k + 1, members] + y[k, members])
        m = mass[members]
        hm, vm = np.average(h, weights=m), np.average(v, weights=m)
        out.append(np.sum(m * (h - hm) * (v - vm)) / np.sum(m * (h - hm) ** 2))
    return np.array(out)
