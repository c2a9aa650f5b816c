"""A scene's grains as a ParaView time series: one VTU per stored sample and a PVD that
collects them, written with meshio.

    python -m workflow.export --store results/<s>/store.h5 [--analysis results/<s>/analysis.h5]
                              [--thermal results/<t>/thermal.h5] --out results/<s>/paraview/grains.pvd

Each VTU holds every node of the sample (grains, molten grains, wall spheres) as points with
``radius``, ``velocity`` (m/s), ``omega_z`` (rad/s), ``heat_J`` (heat created since the start,
J per slab), ``T_adiabatic_K`` (grains; NaN elsewhere), ``molten`` (1 for a molten grain: the store's node of a melt cluster), ``kind``
(0 solid grain, 1 molten grain, 2 lower wall, 3 upper wall) and ``id``; one vertex cell per atom; and
the sample's contacts as line cells between the two atoms' centres with ``fn_N``, ``ft_N``,
``overlap_m``, ``sliding`` and ``contact_kind``.  Contacts across the periodic boundary are left
out of the lines (a straight segment would cross the whole box).  Coordinates are in metres
(z = 0); the PVD's time is the slip in micrometres, so ParaView's time slider scrubs the slip.
With ``--thermal`` (a thermal scene's output over this store) the final and reported grain
temperatures are written too, as one more VTU.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from coupling import stage
from coupling.store import Store

UM = 1e-6


def _kinds(st: Store) -> np.ndarray:
    """0 solid grain, 1 molten grain, 2 lower wall, 3 upper wall (coupling/atomtypes.py)."""
    from coupling import atomtypes
    kind = np.full(st.radius.size, 2, dtype=np.int8)
    kind[st.grains] = 0
    kind[st.grains & np.asarray(st.molten, dtype=bool)] = 1
    kind[st.type == atomtypes.WALL_TOP] = 3
    return kind


def sample_slip(st: Store) -> np.ndarray:
    """The upper wall's slip at each stored sample (m), from the wall series (0 at step 0)."""
    w = st.wall()
    return np.interp(st.steps, np.concatenate([[0], w["step"]]), np.concatenate([[0.0], w["slip_m"]]))


def row_of(st: Store) -> np.ndarray:
    """Row of each node id in the store's /atoms order (ids index the array)."""
    index = np.full(int(st.ids.max()) + 1, -1, dtype=np.int64)
    index[st.ids] = np.arange(st.ids.size)
    return index


def sample_mesh(st: Store, k: int, kind: np.ndarray, t_ad: np.ndarray | None, rows: np.ndarray | None = None):
    import meshio
    rows = row_of(st) if rows is None else rows
    smp = st.sample(k, "x", "y", "vx", "vy", "omegaz", "heat_J")
    n = smp["x"].size
    pts = np.c_[smp["x"], smp["y"], np.zeros(n)]
    c = st.contacts(k)
    keep = c["periodic"] == 0
    a, b = rows[c["id1"][keep]], rows[c["id2"][keep]]
    T = np.full(n, np.nan)
    if t_ad is not None:
        T[st.grains] = t_ad[k]
    point_data = {"radius": st.radius, "velocity": np.c_[smp["vx"], smp["vy"], np.zeros(n)],
                  "omega_z": smp["omegaz"], "heat_J": smp["heat_J"], "T_adiabatic_K": T,
                  "molten": kind.astype(np.int8) == 1, "kind": kind, "id": st.ids}
    point_data = {key: np.asarray(v, dtype=np.int32 if v.dtype == bool else None) for key, v in point_data.items()}
    m = keep.sum()
    cells = [("vertex", np.arange(n, dtype=np.int64)[:, None]), ("line", np.c_[a, b])]
    zeros = np.zeros(n)
    cell_data = {"fn_N": [zeros, c["fn"][keep]], "ft_N": [zeros, c["ft"][keep]],
                 "overlap_m": [zeros, c["overlap"][keep]],
                 "sliding": [np.zeros(n, np.int32), c["sliding"][keep].astype(np.int32)],
                 "contact_kind": [np.full(n, -1, np.int32), c["kind"][keep].astype(np.int32)]}
    assert all(len(v[1]) == m for v in cell_data.values())
    return meshio.Mesh(pts, cells, point_data=point_data, cell_data=cell_data)


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    rows = "\n".join(f'    <DataSet timestep="{t:.6g}" group="" part="0" file={quoteattr(f)}/>' for t, f in entries)
    text = ('<?xml version="1.0"?>\n<!-- written by workflow/export.py: time = slip (um) -->\n'
            '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n  <Collection>\n'
            f"{rows}\n  </Collection>\n</VTKFile>\n")
    with stage.atomic_file(path) as tmp:
        Path(tmp).write_text(text)


def export(store: Path, out: Path, analysis: Path | None = None, thermal: Path | None = None,
           every: int = 1) -> int:
    import h5py
    import meshio
    folder = out.parent
    folder.mkdir(parents=True, exist_ok=True)
    t_ad = None
    if analysis is not None and analysis.exists():
        with h5py.File(analysis) as f:
            if "grains/T_adiabatic_K" in f:
                t_ad = f["grains/T_adiabatic_K"][()]
    entries = []
    t0 = time.time()
    with Store(store) as st:
        kind = _kinds(st)
        rows = row_of(st)
        slip = sample_slip(st)
        ks = list(range(0, slip.size, every))
        if ks[-1] != slip.size - 1:
            ks.append(slip.size - 1)
        for n_done, k in enumerate(ks, 1):
            name = f"grains_{k:05d}.vtu"
            meshio.write(folder / name, sample_mesh(st, k, kind, t_ad, rows), file_format="vtu", binary=True)
            entries.append((slip[k] / UM, name))
            if n_done % 50 == 0 or n_done == len(ks):
                rate = n_done / max(time.time() - t0, 1e-9)
                print(f"[export] {n_done}/{len(ks)} samples, {rate:.1f} samples/s, "
                      f"{(len(ks) - n_done) / rate:.0f} s left", file=sys.stderr, flush=True)
        if thermal is not None:
            _thermal_vtu(st, kind, thermal, folder / "grains_thermal.vtu")
    write_pvd(out, entries)
    print(f"[export] {out}: {len(entries)} samples", file=sys.stderr)
    return 0


def _thermal_vtu(st: Store, kind: np.ndarray, thermal: Path, path: Path) -> None:
    """The last sample's grains with the second pass's final temperature at every velocity."""
    import h5py
    import meshio
    k = st.steps.size - 1
    mesh = sample_mesh(st, k, kind, None)
    with h5py.File(thermal) as f:
        for g in f.values():
            if isinstance(g, h5py.Group) and "T_final_K" in g:
                T = np.full(kind.size, np.nan)
                T[st.grains] = g["T_final_K"][()]
                mesh.point_data[f"T_{g.name.strip('/')}_K"] = T
    meshio.write(path, mesh, file_format="vtu", binary=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--store", required=True, type=Path)
    p.add_argument("--analysis", type=Path)
    p.add_argument("--thermal", type=Path, help="thermal.h5 over this store (final temperatures per velocity)")
    p.add_argument("--every", type=int, default=1, help="every n-th stored sample (default: all)")
    p.add_argument("--out", required=True, type=Path, help="results/<scene>/paraview/grains.pvd")
    a = p.parse_args(argv)
    if a.every < 1:
        p.error(f"--every {a.every}: expected a whole number >= 1")
    if not a.store.exists():
        print(f"[export] FAILED: no store {a.store} (run the scene's store stage first)", file=sys.stderr)
        return 1
    return export(a.store, a.out, a.analysis, a.thermal, a.every)


if __name__ == "__main__":
    sys.exit(main())
