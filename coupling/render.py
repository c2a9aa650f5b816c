"""Figures as files, rendered off-screen: pyvista for grain maps, matplotlib for curves."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

UM = 1e-6


def _pyvista():
    import pyvista as pv
    if not os.environ.get("DISPLAY") or os.environ.get("CI"):
        pv.OFF_SCREEN = True
    return pv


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
               scalar_bar_args={"title": label, "vertical": True})
    if walls is not None:
        wx, wy, wr = walls
        wp = pv.PolyData(np.c_[wx / UM, wy / UM, np.zeros_like(wx)])
        wp["radius"] = wr / UM
        p.add_mesh(wp.glyph(geom=disc, scale="radius", orient=False), color="dimgrey")
    return _finish(p, path, title)


def _finish(p, path, title: str) -> Path:
    """Title, a flat x-y view, the screenshot as a PNG file."""
    if title:
        p.add_text(title, font_size=12)
    p.view_xy()
    p.enable_parallel_projection()
    p.camera.zoom(1.3)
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


def plateau_profiles(path, centres, vx, rate, phi, band_lo, band_hi, *, title=""):
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(11, 5), sharey=True)
    y = centres / UM
    for ax, v, lab in ((axs[0], vx, "horizontal velocity (m/s)"), (axs[1], rate, "shear rate (1/s)"),
                       (axs[2], phi, "solid fraction")):
        ax.plot(v, y, "o-", ms=3)
        ax.axhspan(band_lo / UM, band_hi / UM, color="C1", alpha=0.2, lw=0)
        ax.set_xlabel(lab)
    axs[0].set_ylabel("height (um)")
    fig.suptitle(title + " (plateau average; shaded: shear band)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def profile_maps(path, sample_slip, centres, fields: dict, *, title=""):
    """One colour map per field: slice height versus slip."""
    plt = _plt()
    fig, axs = plt.subplots(len(fields), 1, figsize=(9, 2.6 * len(fields)), sharex=True)
    axs = np.atleast_1d(axs)
    for ax, (lab, (arr, cmap)) in zip(axs, fields.items()):
        m = ax.pcolormesh(sample_slip / UM, centres / UM, np.asarray(arr).T, shading="nearest", cmap=cmap)
        fig.colorbar(m, ax=ax, label=lab)
        ax.set_ylabel("height (um)")
    axs[-1].set_xlabel("slip (um)")
    axs[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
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
               opacity=0.6, scalar_bar_args={"title": "grain mass (kg)"})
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
    sbar = {"title": label, "vertical": True}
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
