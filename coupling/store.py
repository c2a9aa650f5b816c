"""The HDF5 store of one shear run: grains, contacts and walls (layout in docs/store.md).

Everything is SI.  The model is a quasi-2D slab of spheres of thickness ``t`` (attribute
``slab_thickness_m``): forces are those on the slab, stresses are force / (L t).
"""
from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import h5py
import numpy as np

from .dem import read_text_dump
from .geometry import CONTACT_GRAINS, GRAIN, WALL_BOTTOM, WALL_TOP

LAYOUT_VERSION = 1
#: A contact slides when LIGGGHTS clipped its tangential force to the Coulomb limit:
#: |F_t| = mu |F_n| (to this relative tolerance; dumps carry 10 digits).  A sticking
#: contact can exceed mu |F_n| through its tangential damping, so ">=" would be wrong.
SLIDING_TOL = 1e-6

GRAIN_COLUMNS = ("x", "y", "xu", "yu", "vx", "vy", "omegaz", "fx", "fy", "heat_J")
#: dump column of each stored grain field, where it differs from the field's name
DUMP_NAME = {"heat_J": "f_frictionHeat"}
WALL_COLUMNS = ("step", "x_top_m", "y_top_m", "vy_top_m_per_s", "fx_on_top_N", "fy_on_top_N",
                "ke_grains_J", "erot_grains_J", "W_slide_J", "W_roll_J", "W_contacts_J",
                "P_wall_mean_W", "fx_on_top_mean_N", "fy_on_top_mean_N", "W_damp_J", "W_dissipated_J")
# wall.txt of the first version (before W_damp / W_dissipated, and with the rotational energy
# as compute erotate/sphere reports it, 2/5 m r^2 w^2 / 2, where LIGGGHTS integrates 2D
# grains as discs): read with NaN for the missing columns and erot x 1.25
LEGACY_WALL_COLUMNS = 14
CONTACT_COLUMNS = ("id1", "id2", "periodic", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z",
                   "overlap", "cx", "cy", "cz")


def _numbered(folder: Path, prefix: str) -> list[tuple[int, Path]]:
    pat = re.compile(rf"^{prefix}\.(\d+)\.dump$")
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := pat.match(p.name))]
    return sorted(found)


def build(shear_dir, out, *, friction: float, length: float, slab: float, normal_stress: float,
          attrs: dict | None = None, progress: bool = True) -> dict:
    """Gather a shear folder (wall.txt, grains.*.dump, contacts.*.dump) into one HDF5 file."""
    shear_dir = Path(shear_dir)
    wall = np.loadtxt(shear_dir / "wall.txt", ndmin=2)
    gfiles = _numbered(shear_dir, "grains")
    cfiles = _numbered(shear_dir, "contacts")
    if not gfiles:
        raise FileNotFoundError(f"{shear_dir}: no grains.*.dump files")
    steps = [s for s, _ in gfiles]
    if [s for s, _ in cfiles] != steps:
        raise ValueError(f"{shear_dir}: grain and contact dumps are not at the same steps")
    _, cols, first = read_text_dump(gfiles[0][1])
    ci = {c: i for i, c in enumerate(cols)}
    n = first.shape[0]
    ids = first[:, ci["id"]].astype(np.int64)
    if not np.all(np.diff(ids) > 0):
        raise ValueError(f"{gfiles[0][1]}: atoms are not sorted by id")
    kinds = first[:, ci["type"]].astype(np.int32)
    x_top0 = None
    with h5py.File(out, "w") as f:
        f.attrs.update(layout_version=LAYOUT_VERSION, units="SI",
                       convention="quasi-2D slab of spheres: forces per slab, stress = F / (L t)",
                       slab_thickness_m=slab, length_m=length, friction=friction,
                       normal_stress_imposed_Pa=normal_stress, sliding_tol=SLIDING_TOL,
                       **(attrs or {}))
        # -- wall series --------------------------------------------------------
        w = f.create_group("wall")
        x_top0 = wall[0, 1]
        area = length * slab
        if wall.shape[1] == LEGACY_WALL_COLUMNS:
            wall = np.hstack([wall, np.full((wall.shape[0], len(WALL_COLUMNS) - wall.shape[1]), np.nan)])
            wall[:, WALL_COLUMNS.index("erot_grains_J")] *= 1.25
            w.attrs["legacy_columns"] = "W_damp_J and W_dissipated_J not recorded; erot_grains_J rescaled x 1.25"
        if wall.shape[1] != len(WALL_COLUMNS):
            raise ValueError(f"{shear_dir / 'wall.txt'}: {wall.shape[1]} columns, expected {len(WALL_COLUMNS)}")
        for col, name in enumerate(WALL_COLUMNS):
            w.create_dataset(name, data=wall[:, col].astype(np.int64) if col == 0 else wall[:, col])
        # the upper wall moves at exactly V: slip = x_top(step) - x_top(0), and the first
        # row (fix print writes no row at step 0) is at V dt step after the start
        v_dt = (attrs or {}).get("velocity_m_per_s", 0.0) * (attrs or {}).get("timestep_s", 0.0)
        w.create_dataset("slip_m", data=wall[:, 1] - x_top0 + v_dt * wall[0, 0])
        w.create_dataset("shear_stress_Pa", data=-wall[:, 4] / area)
        w.create_dataset("normal_stress_Pa", data=wall[:, 5] / area)
        # -- atoms (constant) ---------------------------------------------------
        a = f.create_group("atoms")
        a.create_dataset("id", data=ids)
        a.create_dataset("type", data=kinds)
        a.create_dataset("radius", data=first[:, ci["radius"]])
        a.create_dataset("mass", data=first[:, ci["mass"]])
        # -- samples ------------------------------------------------------------
        s = f.create_group("samples")
        s.create_dataset("step", data=np.array(steps, dtype=np.int64))
        ds = {c: s.create_dataset(c, shape=(len(steps), n), dtype="f8", chunks=(1, n),
                                  compression="gzip", compression_opts=1) for c in GRAIN_COLUMNS}
        c = f.create_group("contacts")
        offsets = [0]
        parts = {k: [] for k in ("id1", "id2", "periodic", "fn", "ft", "overlap", "cx", "cy",
                                 "sliding", "kind")}
        index_of = np.full(ids.max() + 1, -1, dtype=np.int64)
        index_of[ids] = np.arange(n)
        max_overlap = 0.0
        t_start = time.time()
        for k, ((step, gpath), (_, cpath)) in enumerate(zip(gfiles, cfiles)):
            if progress and k and k % 20 == 0:
                rate = k / (time.time() - t_start)
                print(f"[store] sample {k}/{len(steps)}, {rate:.1f} samples/s, "
                      f"{(len(steps) - k) / rate:.0f} s left", file=sys.stderr, flush=True)
            _, gcols, g = read_text_dump(gpath)
            if g.shape[0] != n or not np.array_equal(g[:, gcols.index("id")].astype(np.int64), ids):
                raise ValueError(f"{gpath}: atom count or ids changed (expected {n} atoms)")
            for col in GRAIN_COLUMNS:
                ds[col][k] = g[:, gcols.index(DUMP_NAME.get(col, col))]
            _, _, cc = read_text_dump(cpath)
            cc = cc.reshape(-1, len(CONTACT_COLUMNS))
            i1 = cc[:, 0].astype(np.int64)
            i2 = cc[:, 1].astype(np.int64)
            fn_vec = cc[:, 3:5]
            ft_vec = cc[:, 6:8]
            fn = np.hypot(fn_vec[:, 0], fn_vec[:, 1])
            ft = np.hypot(ft_vec[:, 0], ft_vec[:, 1])
            t1, t2 = kinds[index_of[i1]], kinds[index_of[i2]]
            # contact kind: CONTACT_GRAINS (grain-grain), or the type of the wall touched
            kind = np.where((t1 == GRAIN) & (t2 == GRAIN), CONTACT_GRAINS, np.maximum(t1, t2))
            sliding = np.abs(ft - friction * fn) <= SLIDING_TOL * friction * fn
            for key, val in (("id1", i1), ("id2", i2), ("periodic", cc[:, 2].astype(np.int8)),
                             ("fn", fn), ("ft", ft), ("overlap", cc[:, 9]), ("cx", cc[:, 10]),
                             ("cy", cc[:, 11]), ("sliding", sliding), ("kind", kind.astype(np.int8))):
                parts[key].append(val)
            offsets.append(offsets[-1] + cc.shape[0])
            if cc.shape[0]:
                max_overlap = max(max_overlap, float(cc[:, 9].max()))
        c.create_dataset("offsets", data=np.array(offsets, dtype=np.int64))
        for key, lst in parts.items():
            c.create_dataset(key, data=np.concatenate(lst) if lst else np.zeros(0),
                             compression="gzip", compression_opts=1)
        c.attrs["sliding_rule"] = f"| |F_t| - {friction} |F_n| | <= {SLIDING_TOL} * {friction} |F_n|"
    return {"samples": len(steps), "atoms": n, "contacts_stored": offsets[-1],
            "max_overlap_m": max_overlap}


class Store:
    """Read access to a store file."""

    def __init__(self, path):
        self.path = Path(path)
        self.f = h5py.File(self.path, "r")
        self.attrs = dict(self.f.attrs)
        a = self.f["atoms"]
        self.ids = a["id"][()]
        self.type = a["type"][()]
        self.radius = a["radius"][()]
        self.mass = a["mass"][()]
        self.steps = self.f["samples/step"][()]
        self.offsets = self.f["contacts/offsets"][()]

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def grains(self) -> np.ndarray:
        return self.type == GRAIN

    def wall(self) -> dict:
        return {k: v[()] for k, v in self.f["wall"].items()}

    def sample(self, k: int, *cols) -> dict:
        return {c: self.f["samples"][c][k] for c in (cols or GRAIN_COLUMNS)}

    def field(self, col: str) -> np.ndarray:
        return self.f["samples"][col][()]

    def contacts(self, k: int) -> dict:
        lo, hi = self.offsets[k], self.offsets[k + 1]
        return {key: ds[lo:hi] for key, ds in self.f["contacts"].items() if key != "offsets"}

    def time_s(self) -> np.ndarray:
        return self.steps * self.attrs["timestep_s"]
