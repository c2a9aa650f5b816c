"""Figures as files, rendered off-screen: pyvista for grain maps, matplotlib for curves."""
from __future__ import annotations

import ctypes.util
import os
from pathlib import Path

import numpy as np

UM = 1e-6


def _pyvista():
    headless = not os.environ.get("DISPLAY") or os.environ.get("CI")
    if headless and ctypes.util.find_library("EGL"):
        # without an X server VTK's wheel tries X first, warns "bad X server connection" in
        # every figure stage's log, then falls back to EGL: go there directly (the same pixels)
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv
    if headless:
        pv.OFF_SCREEN = True
    return pv


def _bar(title: str) -> dict:
    """A vertical colour bar in the right band that ``frame`` leaves free."""
    return {"title": title, "vertical": True, "position_x": 0.87, "position_y": 0.12, "width": 0.06,
            "height": 0.7, "title_font_size": 14, "label_font_size": 12, "fmt": "%.4g"}


def grain_map(path, x, y, radius, values, *, label: str, walls=None, cmap="viridis",
              clim=None, title: str = "", window=(1600, 900)):
    """Discs of the given radii at (x, y), coloured by ``values`` (NaN drawn grey);
    ``walls`` = (x, y, radius) of wall atoms drawn dark grey.  Saves a PNG."""
    pv = _pyvista()
    disc = pv.Disc(inner=0.0, outer=1.0, r_res=1, c_res=24)
    pts = pv.PolyData(np.c_[x / UM, y / UM, np.zeros_like(x)])
    pts["radius"] = radius / UM
    pts[label] = values
    glyphs = pts.glyph(geom=disc, scale="radius", orient=False)
    p = pv.Plotter(off_screen=True, window_size=list(window))
    p.add_mesh(glyphs, scalars=label, cmap=cmap, clim=clim, nan_color="lightgrey",
               scalar_bar_args=_bar(label))
    if walls is not None:
        wx, wy, wr = walls
        wp = pv.PolyData(np.c_[wx / UM, wy / UM, np.zeros_like(wx)])
        wp["radius"] = wr / UM
        p.add_mesh(wp.glyph(geom=disc, scale="radius", orient=False), color="dimgrey")
    return _finish(p, path, title)


def frame(p, bounds=None, title_band: float = 0.1, bar_band: float = 0.16, bottom_band: float = 0.07,
          left_band: float = 0.06) -> None:
    """A flat x-y view that shows all of ``bounds`` (default: every mesh of the plotter) inside
    the bands left free for the title (top), the colour bar (right) and the axes' labels
    (bottom, left), whatever the picture's aspect (a tall rock crop or a wide gouge)."""
    xmin, xmax, ymin, ymax = (bounds or p.bounds)[:4]
    w, h = p.window_size
    aspect = w / h
    p.view_xy()
    p.enable_parallel_projection()
    # parallel_scale = half the height of the view, in data units
    scale = 1.03 * max((ymax - ymin) / (2 * (1 - title_band - bottom_band)),
                       (xmax - xmin) / (2 * aspect * (1 - bar_band - left_band)))
    cx = 0.5 * (xmin + xmax) + scale * aspect * (bar_band - left_band)
    cy = 0.5 * (ymin + ymax) + scale * (title_band - bottom_band)
    cam = p.camera
    dist = cam.distance
    cam.focal_point = (cx, cy, 0.0)
    cam.position = (cx, cy, dist)
    cam.up = (0.0, 1.0, 0.0)
    cam.parallel_scale = scale


def _finish(p, path, title: str) -> Path:
    """Title in its own band at the top, the content framed below it with its axes in um, the
    screenshot as a PNG."""
    bounds = p.bounds
    p.show_bounds(bounds=bounds, grid=False, location="front", xtitle="x (um)", ytitle="y (um)", ztitle="",
                  show_zaxis=False, show_zlabels=False, ticks="outside", font_size=10, color="black",
                  use_2d=True)
    frame(p, bounds, title_band=0.12)
    if title:
        p.add_text(title, position="upper_edge", font_size=11)
    p.screenshot(str(path))
    p.close()
    return Path(path)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def friction_curves(path, slip, mu, mu_ma, dilation, *, mu_steady, plateau_from, title=""):
    plt = _plt()
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a.plot(slip / UM, mu, lw=0.4, color="0.6", label="raw")
    a.plot(slip / UM, mu_ma, lw=1.5, color="C0", label="moving average")
    a.axhline(mu_steady, color="C3", ls="--", lw=1, label=f"plateau mean {mu_steady:.3f}")
    a.axvline(plateau_from / UM, color="0.3", ls=":", lw=1)
    a.set_ylabel("friction coefficient  tau / sigma_n")
    a.legend(loc="upper right")
    a.set_title(title)
    b.plot(slip / UM, dilation / UM, color="C2")
    b.set_xlabel("slip (um)")
    b.set_ylabel("dilation of the upper wall (um)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plateau_profiles(path, centres, vx, rate, phi, band_lo, band_hi, *, zone=None, surfaces=None, title=""):
    """Plateau-averaged profiles (NaN slices, outside the gouge, left out); shaded: the shear
    band; ``zone`` = (lo, hi): the accommodation zone, dashed; ``surfaces`` = (y_bot, y_top):
    the walls' mean surfaces, dotted."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(11, 5), sharey=True)
    y = centres / UM
    for ax, v, lab in ((axs[0], vx, "horizontal velocity (m/s)"), (axs[1], rate, "shear rate (1/s)"),
                       (axs[2], phi, "solid fraction")):
        ax.plot(v, y, "o-", ms=3)
        ax.axhspan(band_lo / UM, band_hi / UM, color="C1", alpha=0.2, lw=0)
        for yy in (zone or ()):
            ax.axhline(yy / UM, color="C3", ls="--", lw=1)
        for yy in (surfaces or ()):
            ax.axhline(yy / UM, color="0.3", ls=":", lw=1)
        ax.set_xlabel(lab)
    axs[0].set_ylabel("height (um)")
    extra = "; dashed: accommodation zone 5-95 % of V" if zone else ""
    fig.suptitle(title + f" (plateau average; shaded: shear band{extra})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def colour_limits(arr) -> tuple[float, float] | None:
    """Colour limits of a map from its finite values only (the NaN slices outside the gouge
    do not count); None if there is none."""
    a = np.asarray(arr, float)
    a = a[np.isfinite(a)]
    return (float(a.min()), float(a.max())) if a.size else None


def profile_maps(path, sample_slip, centres, fields: dict, *, surfaces=None, title=""):
    """One colour map per field: slice height versus slip.  A field is (array, cmap) on
    ``sample_slip``, or (array, cmap, slip) on its own slips (e.g. the intervals between
    samples).  NaN slices (outside the gouge) are left blank and the colour scale is that of
    the finite values; ``surfaces`` = (slip, y_bot, y_top) draws the walls' surfaces."""
    plt = _plt()
    fig, axs = plt.subplots(len(fields), 1, figsize=(9, 2.6 * len(fields)), sharex=True)
    axs = np.atleast_1d(axs)
    for ax, (lab, spec) in zip(axs, fields.items()):
        arr, cmap = spec[0], spec[1]
        xs = spec[2] if len(spec) > 2 else sample_slip
        data = np.ma.masked_invalid(np.asarray(arr, float).T)
        lim = colour_limits(arr)
        m = ax.pcolormesh(np.asarray(xs) / UM, centres / UM, data, shading="nearest", cmap=cmap,
                          vmin=lim[0] if lim else None, vmax=lim[1] if lim else None)
        fig.colorbar(m, ax=ax, label=lab)
        if surfaces is not None:
            ss, yb, yt = surfaces
            ax.plot(np.asarray(ss) / UM, np.asarray(yb) / UM, color="w", lw=0.8)
            ax.plot(np.asarray(ss) / UM, np.asarray(yt) / UM, color="w", lw=0.8)
        ax.set_ylabel("height (um)")
    axs[-1].set_xlabel("slip (um)")
    axs[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def velocity_profiles(path, curves, *, title=""):
    """Normalised velocity profiles of several runs in one figure: ``curves`` = list of
    dicts with ``label``, ``xi`` (height across the gouge, 0 at the lower wall's surface, 1
    at the upper one), ``u`` (vx / V) and ``zone`` = (xi_lo, xi_hi), the accommodation zone,
    drawn as a band of the curve's colour at its side."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 6))
    n = max(len(curves), 1)
    for k, c in enumerate(curves):
        col = f"C{k}"
        ax.plot(c["u"], c["xi"], "o-", ms=2.5, lw=1.2, color=col,
                label=f"{c['label']}: zone {c.get('zone_um', float('nan')):.1f} um")
        if len(c["u"]):      # the walls close the profile (vx = 0 and V at their surfaces), as in the zone
            ax.plot([0.0, c["u"][0]], [0.0, c["xi"][0]], ls="--", lw=0.8, color=col)
            ax.plot([c["u"][-1], 1.0], [c["xi"][-1], 1.0], ls="--", lw=0.8, color=col)
        lo, hi = c["zone"]
        x0 = 1.04 + 0.05 * k
        ax.plot([x0, x0], [lo, hi], color=col, lw=5, solid_capstyle="butt")
        ax.axhline(lo, color=col, ls=":", lw=0.8)
        ax.axhline(hi, color=col, ls=":", lw=0.8)
    ax.axvline(0.05, color="0.5", ls="--", lw=0.8)
    ax.axvline(0.95, color="0.5", ls="--", lw=0.8)
    ax.set_xlim(-0.1, 1.06 + 0.05 * n)
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("vx / V (plateau average)")
    ax.set_ylabel("height across the gouge (0: lower wall surface, 1: upper)")
    ax.set_title(title or "velocity profiles; bars: accommodation zones (5-95 % of V)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _segments(pv, x0, y0, x1, y1, length):
    """Line segments (drawn to the nearest periodic image of their end)."""
    dx = x1 - x0
    dx = dx - length * np.rint(dx / length)
    n = x0.size
    pts = np.empty((2 * n, 3))
    pts[0::2] = np.c_[x0, y0, np.zeros(n)] / UM
    pts[1::2] = np.c_[x0 + dx, y1, np.zeros(n)] / UM
    lines = np.c_[np.full(n, 2), np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)].ravel()
    return pv.PolyData(pts, lines=lines)


def network_map(path, x, y, radius, mass, i, j, length, *, wall_links=None, title="", window=(1600, 900)):
    """The contact network on the grains: grain-grain links as red lines between centres,
    grain-wall links (``wall_links`` = x0, y0, x1, y1) as blue lines to the wall sphere,
    grains drawn as discs whose area is proportional to their mass, coloured by mass."""
    pv = _pyvista()
    segs = _segments(pv, x[i], y[i], x[j], y[j], length)
    disc = pv.Disc(inner=0.0, outer=1.0, r_res=1, c_res=20)
    gp = pv.PolyData(np.c_[x / UM, y / UM, np.zeros_like(x)])
    gp["radius"] = 0.6 * (radius.mean() / UM) * np.sqrt(mass / mass.mean())   # drawn area ~ mass
    gp["mass (kg)"] = mass
    p = pv.Plotter(off_screen=True, window_size=list(window))
    p.add_mesh(gp.glyph(geom=disc, scale="radius", orient=False), scalars="mass (kg)", cmap="Greys",
               opacity=0.6, scalar_bar_args=_bar("grain mass (kg)"))
    p.add_mesh(segs, color="crimson", line_width=1.5)
    if wall_links is not None and len(wall_links[0]):
        p.add_mesh(_segments(pv, *wall_links, length), color="royalblue", line_width=1.5)
    return _finish(p, path, title)


def rock_and_grains(path, rocks, grains, *, label: str = "T (K)", clim=None, cmap="inferno",
                    title: str = "", window=(1400, 1000)):
    """The rock fields and the grains between them in one flat picture.  ``rocks`` = list of
    pyvista grids (coordinates in m, already placed) with point data ``label``; ``grains`` =
    (x, y, radius, values).  Saves a PNG."""
    pv = _pyvista()
    p = pv.Plotter(off_screen=True, window_size=list(window))
    sbar = _bar(label)
    for grid in rocks:
        g = grid.copy()
        g.points = g.points / UM
        p.add_mesh(g, scalars=label, cmap=cmap, clim=clim, scalar_bar_args=sbar, show_scalar_bar=True)
    x, y, r, v = grains
    disc = pv.Disc(inner=0.0, outer=1.0, r_res=1, c_res=24)
    pts = pv.PolyData(np.c_[x / UM, y / UM, np.full_like(x, 0.01)])
    pts["radius"] = r / UM
    pts[label] = v
    p.add_mesh(pts.glyph(geom=disc, scale="radius", orient=False), scalars=label, cmap=cmap, clim=clim,
               show_scalar_bar=False)
    return _finish(p, path, title)
