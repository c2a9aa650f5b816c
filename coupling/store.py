"""The HDF5 store of one shear run: grains, contacts and walls (layout in docs/store.md).

Everything is SI.  The model is a quasi-2D slab of spheres of thickness ``t`` (attribute
``slab_thickness_m``): forces are those on the slab, stresses are force / (L t).
"""
from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

import h5py
import numpy as np

from .dem import StepMap, read_text_dump
from .atomtypes import MELT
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
                "P_wall_mean_W", "fx_on_top_mean_N", "fy_on_top_mean_N", "W_damp_J", "W_dissipated_J",
                "W_melt_contacts_J", "Q_dashpot_J", "E_bond_J", "E_area_J")
#: wall.txt of the second version (before the melt clusters): read with the melt columns 0,
#: which they were (no melt type then)
DRY_WALL_COLUMNS = 16
# wall.txt of the first version (before W_damp / W_dissipated, and with the rotational energy
# as compute erotate/sphere reports it, 2/5 m r^2 w^2 / 2, where LIGGGHTS integrates 2D
# grains as discs): read with NaN for the missing columns and erot x 1.25
LEGACY_WALL_COLUMNS = 14
CONTACT_COLUMNS = ("id1", "id2", "periodic", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z",
                   "overlap", "cx", "cy", "cz")


class Clusters:
    """Puts each molten grain back together from its melt spheres (``shear/clusters.json``):
    the store has one node per grain, as the network and the analyses want (SPEC 6: the
    thermal network treats a cluster as one node).

    A molten grain's node: id and radius of the grain it was, type GRAIN, mass the sum of
    its spheres', position and velocity their centre of mass (unwrapped, then wrapped into
    the box), spin their angular momentum about it over their moment of inertia, force and
    heat their sums.  Contacts: between the spheres of one cluster dropped; the others
    between the same two grains merged into one (forces summed as vectors, the largest
    overlap, the mean contact point)."""

    def __init__(self, table: dict, ids: np.ndarray, kinds: np.ndarray, radius: np.ndarray,
                 mass: np.ndarray, length: float):
        sphere = np.asarray(table["sphere_id"], dtype=np.int64)
        grain_of = dict(zip(sphere.tolist(), np.asarray(table["grain_id"], dtype=np.int64).tolist()))
        molten = np.asarray(table["molten_grains"], dtype=np.int64)
        is_sphere = np.isin(ids, sphere)
        owner = np.where(is_sphere, [grain_of.get(int(i), -1) for i in ids], ids)
        self.node_ids = np.unique(owner)
        self.node = np.searchsorted(self.node_ids, owner)      # atom row -> node row
        self.n = self.node_ids.size
        self.length = length
        self.is_sphere = is_sphere
        self.molten = np.isin(self.node_ids, molten)
        #: the spheres' mass scaling (melt.density_scale): their dynamics use the scaled
        #: masses; a molten grain's node gets its own (unscaled) mass, its heat capacity's
        self.density_scale = float(table.get("density_scale", 1.0))
        self.dynamic_mass = np.bincount(self.node, weights=mass, minlength=self.n)
        self.mass = np.where(self.molten, self.dynamic_mass / self.density_scale, self.dynamic_mass)
        self.atom_mass = mass
        self.atom_radius = radius
        self.type = np.zeros(self.n, dtype=np.int32)
        self.radius = np.zeros(self.n)
        solo = ~is_sphere
        self.type[self.node[solo]] = kinds[solo]
        self.radius[self.node[solo]] = radius[solo]
        self.type[self.molten] = GRAIN
        self.radius[np.searchsorted(self.node_ids, molten)] = np.asarray(table["grain_radius_m"], dtype=float)
        # row of the first atom of each node (solid grains and walls: their own row)
        self.first = np.full(self.n, -1, dtype=np.int64)
        self.first[self.node[::-1]] = np.arange(ids.size)[::-1]

    def fields(self, g: np.ndarray, col: dict) -> dict:
        """Node values of GRAIN_COLUMNS from one grains dump (``col``: column index)."""
        m, node = self.atom_mass, self.node
        msum = self.dynamic_mass

        def mean(a):
            return np.bincount(node, weights=m * a, minlength=self.n) / msum

        def total(a):
            return np.bincount(node, weights=a, minlength=self.n)

        out = {}
        xu, yu = g[:, col["xu"]], g[:, col["yu"]]
        vx, vy = g[:, col["vx"]], g[:, col["vy"]]
        out["xu"], out["yu"] = mean(xu), mean(yu)
        out["x"] = out["xu"] - self.length * np.floor(out["xu"] / self.length)
        out["y"] = out["yu"]
        out["vx"], out["vy"] = mean(vx), mean(vy)
        rx, ry = xu - out["xu"][node], yu - out["yu"][node]
        spin = 0.5 * m * self.atom_radius ** 2
        ang = total(m * (rx * (vy - out["vy"][node]) - ry * (vx - out["vx"][node])) + spin * g[:, col["omegaz"]])
        inertia = total(m * (rx ** 2 + ry ** 2) + spin)
        out["omegaz"] = ang / inertia
        out["fx"], out["fy"] = total(g[:, col["fx"]]), total(g[:, col["fy"]])
        out["heat_J"] = total(g[:, col[DUMP_NAME["heat_J"]]])
        # solid grains and walls: their own values, exactly
        solo = ~self.molten
        for c in GRAIN_COLUMNS:
            out[c][solo] = g[self.first[solo], col[DUMP_NAME.get(c, c)]]
        return out

    def contacts(self, index_of: np.ndarray, cc: np.ndarray, merge_all: bool = True) -> np.ndarray:
        """Contact rows (CONTACT_COLUMNS) between nodes, with node ids.  ``merge_all`` False:
        only the contacts of a molten grain are merged per pair; the others are kept as they
        are (clumped grains: two clumps touching at two places are two contacts)."""
        n1 = self.node[index_of[cc[:, 0].astype(np.int64)]]
        n2 = self.node[index_of[cc[:, 1].astype(np.int64)]]
        keep = n1 != n2
        cc, n1, n2 = cc[keep], n1[keep], n2[keep]
        if not merge_all:
            solid = ~(self.molten[n1] | self.molten[n2])
            other = cc[solid].copy()
            other[:, 0], other[:, 1] = self.node_ids[n1[solid]], self.node_ids[n2[solid]]
            return np.vstack([other, self._merged(cc[~solid], n1[~solid], n2[~solid])])
        return self._merged(cc, n1, n2)

    def _merged(self, cc: np.ndarray, n1: np.ndarray, n2: np.ndarray) -> np.ndarray:
        """The contacts of each pair of nodes merged into one row."""
        flip = n1 > n2                        # one orientation per pair: forces on the smaller node
        a, b = np.where(flip, n2, n1), np.where(flip, n1, n2)
        sign = np.where(flip, -1.0, 1.0)[:, None]
        pair, inv = np.unique(a * self.n + b, return_inverse=True)
        out = np.zeros((pair.size, len(CONTACT_COLUMNS)))
        out[:, 0] = self.node_ids[pair // self.n]
        out[:, 1] = self.node_ids[pair % self.n]
        np.maximum.at(out[:, 2], inv, cc[:, 2])
        for k in (3, 4, 5, 6, 7, 8):
            np.add.at(out[:, k], inv, (sign[:, 0] * cc[:, k]))
        np.maximum.at(out[:, 9], inv, cc[:, 9])
        count = np.bincount(inv, minlength=pair.size)
        for k in (10, 11, 12):
            out[:, k] = np.bincount(inv, weights=cc[:, k], minlength=pair.size) / count
        return out


class FlashClumps:
    """Melting on the fly with clumped grains: each sample put back together to the first
    sample's grains in two steps, as a clumped run with placed melt is (``ClumpMap``, then
    ``Clusters``): the clumps still solid from their spheres, the molten ones from their melt
    spheres (molecule id: the grain's).  The maps are made again when a sample's atoms change
    (clumps converted); every grain's unwrapped position is followed through them here
    (``fields``), not by the maps."""

    def __init__(self, table: dict, length: float):
        self.table, self.length = table, length
        self.sphere_of = dict(zip(table["sphere_id"], range(len(table["sphere_id"]))))
        self.radius_of = dict(zip(table["body_grain_id"], table["grain_radius_m"]))
        self.clumps = self.clusters = None
        self._last = None                   # the last sample's (x, xu) of every grain

    def rebuild(self, gid, kinds, radius, mass, mol):
        from .clumps import ClumpMap
        t = self.table
        keep = [self.sphere_of[i] for i in gid.tolist() if i in self.sphere_of]
        alive = sorted({t["grain_id"][k] for k in keep})
        body = {g: k for k, g in enumerate(t["body_grain_id"])}
        sub = {"sphere_id": [t["sphere_id"][k] for k in keep], "grain_id": [t["grain_id"][k] for k in keep],
               "weight": [t["weight"][k] for k in keep], "body_grain_id": alive,
               "grain_radius_m": [t["grain_radius_m"][body[g]] for g in alive],
               "grain_mass_kg": [t["grain_mass_kg"][body[g]] for g in alive]}
        cm = ClumpMap(sub, gid, kinds, self.length)
        cm.constants(radius, mass)
        sph = kinds == MELT
        molten = np.unique(mol[sph])
        self.clumps = cm
        self.clusters = Clusters({"sphere_id": gid[sph].tolist(), "grain_id": mol[sph].tolist(),
                                  "molten_grains": molten.tolist(),
                                  "grain_radius_m": [self.radius_of[int(i)] for i in molten]},
                                 cm.node_ids, cm.type, cm.radius, cm.mass, self.length)
        self.clump_index = np.full(int(cm.node_ids.max()) + 1, -1, dtype=np.int64)
        self.clump_index[cm.node_ids] = np.arange(cm.n)
        return self.clusters

    def fields(self, g: np.ndarray, col: dict):
        """The grains' GRAIN_COLUMNS, their conducted heat and their melt fractions (a molten
        grain's: 1; a solid clump's: its first sphere's, the body's own)."""
        nf = self.clumps.fields(g, col)
        g2 = np.column_stack([nf[c] for c in GRAIN_COLUMNS])
        out = self.clusters.fields(g2, {DUMP_NAME.get(c, c): i for i, c in enumerate(GRAIN_COLUMNS)})
        cl = self.clusters
        cond = np.bincount(cl.node, weights=np.bincount(self.clumps.node, weights=g[:, col["f_conductedHeat"]],
                                                        minlength=self.clumps.n), minlength=cl.n)
        frac = np.ones(cl.n)
        solo = ~cl.molten
        frac[solo] = g[self.clumps.first[cl.first[solo]], col["f_meltFraction"]]
        # every grain's unwrapped position followed from sample to sample by the minimum image:
        # a cluster's spheres are unwrapped by the image flags fix rigid kept for its body,
        # not by the clump's path the store followed
        if self._last is not None:
            step = out["x"] - self._last[0]
            out["xu"] = self._last[1] + step - self.length * np.rint(step / self.length)
        self._last = (out["x"].copy(), out["xu"].copy())
        return out, cond, frac

    def contacts(self, index_of: np.ndarray, cc: np.ndarray) -> np.ndarray:
        return self.clusters.contacts(self.clump_index, self.clumps.contacts(index_of, cc), merge_all=False)


def _numbered(folder: Path, prefix: str) -> list[tuple[int, Path]]:
    pat = re.compile(rf"^{prefix}\.(\d+)\.dump$")
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := pat.match(p.name))]
    return sorted(found)


def build(shear_dir, out, *, friction: float, length: float, slab: float, normal_stress: float,
          attrs: dict | None = None, progress: bool = True, step_map=None) -> dict:
    """Gather a shear folder (wall.txt, grains.*.dump, contacts.*.dump) into one HDF5 file.
    ``step_map`` (coupling.dem.StepMap, the shear manifest's): the LIGGGHTS steps of a run
    begun at a larger step, stored in steps of its final one."""
    shear_dir = Path(shear_dir)
    smap = step_map or StepMap()
    wall = np.loadtxt(shear_dir / "wall.txt", ndmin=2)
    wall[:, 0] = smap(wall[:, 0].astype(np.int64))
    gfiles = [(smap(s), p) for s, p in _numbered(shear_dir, "grains")]
    cfiles = [(smap(s), p) for s, p in _numbered(shear_dir, "contacts")]
    if not gfiles:
        raise FileNotFoundError(f"{shear_dir}: no grains.*.dump files")
    steps = [s for s, _ in gfiles]
    if [s for s, _ in cfiles] != steps:
        raise ValueError(f"{shear_dir}: grain and contact dumps are not at the same steps")
    _, cols, first = read_text_dump(gfiles[0][1])
    ci = {c: i for i, c in enumerate(cols)}
    n_atoms = first.shape[0]
    atom_ids = first[:, ci["id"]].astype(np.int64)
    if not np.all(np.diff(atom_ids) > 0):
        raise ValueError(f"{gfiles[0][1]}: atoms are not sorted by id")
    atom_kinds = first[:, ci["type"]].astype(np.int32)
    table = shear_dir / "clusters.json"
    clusters = None
    # melting on the fly ([flash]: dumps with the molecule id): the grains that melt during the
    # run become clusters of spheres carrying their grain's id as molecule id; every sample
    # is put back together to the first sample's grains (all solid: a run starts dry)
    flash = "mol" in cols and not table.exists()
    radius_of = dict(zip(atom_ids.tolist(), first[:, ci["radius"]].tolist())) if flash else None
    if flash and np.any(atom_kinds == MELT):
        raise ValueError(f"{gfiles[0][1]}: melting on the fly must start from solid grains (melt spheres at the first sample)")
    clumpmap = None
    if (shear_dir / "clumps.json").exists():
        # clumped grains (issue 14): one node per grain, its spheres put together; with placed
        # melt, the clusters' spheres (nodes of their own here) put together next
        from .clumps import ClumpMap
        clumpmap = ClumpMap(json.loads((shear_dir / "clumps.json").read_text()), atom_ids, atom_kinds, length)
        clumpmap.constants(first[:, ci["radius"]], first[:, ci["mass"]])
        ids, kinds, n = clumpmap.node_ids, clumpmap.type, clumpmap.n
        if table.exists():
            tab = json.loads(table.read_text())
            clusters = Clusters(tab, clumpmap.node_ids, clumpmap.type, clumpmap.radius, clumpmap.mass, length)
            ids, kinds, n = clusters.node_ids, clusters.type, clusters.n
            clump_index = np.full(clumpmap.node_ids.max() + 1, -1, dtype=np.int64)
            clump_index[clumpmap.node_ids] = np.arange(clumpmap.n)
    elif table.exists():
        tab = json.loads(table.read_text())
        clusters = Clusters(tab, atom_ids, atom_kinds, first[:, ci["radius"]],
                            first[:, ci["mass"]], length)
        ids, kinds, n = clusters.node_ids, clusters.type, clusters.n
    else:
        ids, kinds, n = atom_ids, atom_kinds, n_atoms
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
        if wall.shape[1] == DRY_WALL_COLUMNS:
            wall = np.hstack([wall, np.zeros((wall.shape[0], len(WALL_COLUMNS) - wall.shape[1]))])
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
        # melting on the fly: flash.txt, printed at the wall series' steps
        if (shear_dir / "flash.txt").exists():
            fl = np.loadtxt(shear_dir / "flash.txt", ndmin=2)
            fl[:, 0] = smap(fl[:, 0].astype(np.int64))
            if fl.shape[0] != wall.shape[0] or not np.array_equal(fl[:, 0], wall[:, 0]):
                raise ValueError(f"{shear_dir / 'flash.txt'}: not at the steps of wall.txt")
            w.create_dataset("grains_converted", data=fl[:, 1])
            w.create_dataset("E_converted_J", data=fl[:, 2])
            w.create_dataset("log10_eta_mean", data=fl[:, 3])
        # -- atoms (constant) ---------------------------------------------------
        a = f.create_group("atoms")
        a.create_dataset("id", data=ids)
        a.create_dataset("type", data=kinds)
        a.create_dataset("radius", data=clusters.radius if clusters else clumpmap.radius if clumpmap
                         else first[:, ci["radius"]])
        a.create_dataset("mass", data=clusters.mass if clusters else clumpmap.mass if clumpmap else first[:, ci["mass"]])
        a.create_dataset("molten", data=clusters.molten if clusters else np.zeros(n, dtype=bool))
        # the mass the dynamics used: /atoms/mass times melt.density_scale for molten grains
        a.create_dataset("dynamic_mass", data=clusters.dynamic_mass if clusters else clumpmap.mass if clumpmap
                         else first[:, ci["mass"]])
        f.attrs["clump_spheres"] = int(clumpmap.is_sphere.sum()) if clumpmap else 0
        if clusters:
            # the melt spheres themselves, for what a grain's centre cannot say (where a
            # deformed cluster's area lies: the solid-fraction profile)
            sp = f.create_group("spheres")
            rows = np.nonzero(clusters.is_sphere)[0]
            sp.create_dataset("node", data=clusters.node[rows])
            if clumpmap:                     # the clusters' rows among the clump map's nodes: their atoms' rows
                rows = clumpmap.first[rows]
            sp.create_dataset("id", data=atom_ids[rows])
            sp.create_dataset("radius", data=first[rows, ci["radius"]])
            # where a cluster's area lies: its lattice triangles (rows of /spheres), which
            # tile its interior without overlap, and the ring between them and the grain's
            # outline (grain area less the triangles' rest area), shared by its boundary
            # spheres (those with fewer than 6 bonds)
            topo = shear_dir / "topology.txt"
            if topo.exists():
                from .melt import read_topology
                tri, ring = [], np.zeros(rows.size)
                radius_of = dict(zip(tab["molten_grains"], tab["grain_radius_m"]))
                row_of = {int(t): k for k, t in enumerate(atom_ids[rows])}
                for cl in read_topology(topo):
                    a0 = sum(t[3] for t in cl.triangles)
                    tri += [[cl.tags[a], cl.tags[b], cl.tags[c]] for a, b, c, _, _ in cl.triangles]
                    bonds = np.bincount([m for a, b, *_ in cl.bonds for m in (a, b)], minlength=len(cl.tags))
                    edge = [cl.tags[m] for m in np.nonzero(bonds < 6)[0]] or cl.tags
                    for t in edge:
                        ring[row_of[t]] = (np.pi * radius_of[cl.grain] ** 2 - a0) / len(edge)
                sp.create_dataset("triangles", data=np.searchsorted(atom_ids[rows], np.array(tri, dtype=np.int64)))
                sp.create_dataset("ring_area_m2", data=ring)
            sph = {c: sp.create_dataset(c, shape=(len(steps), rows.size), dtype="f8", chunks=(1, rows.size),
                                        compression="gzip", compression_opts=1) for c in ("x", "y")}
        f.attrs["melt_spheres"] = int(clusters.is_sphere.sum()) if clusters else 0
        f.attrs["melt_density_scale"] = clusters.density_scale if clusters else 1.0
        # -- samples ------------------------------------------------------------
        s = f.create_group("samples")
        s.create_dataset("step", data=np.array(steps, dtype=np.int64))
        ds = {c: s.create_dataset(c, shape=(len(steps), n), dtype="f8", chunks=(1, n),
                                  compression="gzip", compression_opts=1) for c in GRAIN_COLUMNS}
        # the heat each atom received by conduction in the run ([inrun] conduction: dumps with
        # f_conductedHeat); absent otherwise
        conducted = None
        if gfiles and "f_conductedHeat" in read_text_dump(gfiles[0][1])[1]:
            conducted = s.create_dataset("conducted_J", shape=(len(steps), n), dtype="f8", chunks=(1, n),
                                         compression="gzip", compression_opts=1)
        if flash:
            # which grains are molten at each sample, and each grain's share of its latent heat
            s_molten = s.create_dataset("molten", shape=(len(steps), n), dtype="i1", chunks=(1, n),
                                        compression="gzip", compression_opts=1)
            s_fraction = s.create_dataset("melt_fraction", shape=(len(steps), n), dtype="f8", chunks=(1, n),
                                          compression="gzip", compression_opts=1)
            flash_map, flash_ids, flash_clumps = None, None, None
        # normal elastic energy of the contacts of the atoms (melt spheres included), for the audit
        e_contacts = s.create_dataset("contact_elastic_J", shape=(len(steps),), dtype="f8")
        c = f.create_group("contacts")
        offsets = [0]
        parts = {k: [] for k in ("id1", "id2", "periodic", "fn", "ft", "overlap", "cx", "cy",
                                 "sliding", "kind")}
        index_of = np.full(atom_ids.max() + 1, -1, dtype=np.int64)
        index_of[atom_ids] = np.arange(n_atoms)
        node_index = np.full(ids.max() + 1, -1, dtype=np.int64)
        node_index[ids] = np.arange(n)
        max_overlap = 0.0
        t_start = time.time()
        for k, ((step, gpath), (_, cpath)) in enumerate(zip(gfiles, cfiles)):
            if progress and k and k % 20 == 0:
                rate = k / (time.time() - t_start)
                print(f"[store] sample {k}/{len(steps)}, {rate:.1f} samples/s, "
                      f"{(len(steps) - k) / rate:.0f} s left", file=sys.stderr, flush=True)
            _, gcols, g = read_text_dump(gpath)
            gid = g[:, gcols.index("id")].astype(np.int64)
            if flash and clumpmap:
                col = {c: i for i, c in enumerate(gcols)}
                if flash_ids is None or not np.array_equal(gid, flash_ids):
                    # the atoms changed (clumps converted): this sample's maps of atoms to grains
                    if flash_clumps is None:
                        flash_clumps = FlashClumps(json.loads((shear_dir / "clumps.json").read_text()), length)
                    flash_map = flash_clumps.rebuild(gid, g[:, col["type"]].astype(np.int32), g[:, col["radius"]],
                                                     g[:, col["mass"]], g[:, col["mol"]].astype(np.int64))
                    if not np.array_equal(flash_map.node_ids, ids):
                        raise ValueError(f"{gpath}: its atoms do not make the first sample's grains again")
                    flash_ids = gid
                    index_of = np.full(max(int(gid.max()), int(atom_ids.max())) + 1, -1, dtype=np.int64)
                    index_of[gid] = np.arange(gid.size)
                node_fields, conducted[k], s_fraction[k] = flash_clumps.fields(g, col)
                for col_name in GRAIN_COLUMNS:
                    ds[col_name][k] = node_fields[col_name]
                s_molten[k] = flash_map.molten
            elif flash:
                col = {c: i for i, c in enumerate(gcols)}
                if flash_ids is None or not np.array_equal(gid, flash_ids):
                    # the atoms changed (grains converted): this sample's map of atoms to grains
                    kind_k = g[:, col["type"]].astype(np.int32)
                    sph = kind_k == MELT
                    grains_of = g[sph, col["mol"]].astype(np.int64)
                    molten_ids = np.unique(grains_of)
                    flash_map = Clusters({"sphere_id": gid[sph].tolist(), "grain_id": grains_of.tolist(),
                                          "molten_grains": molten_ids.tolist(),
                                          "grain_radius_m": [radius_of[int(i)] for i in molten_ids]},
                                         gid, kind_k, g[:, col["radius"]], g[:, col["mass"]], length)
                    if not np.array_equal(flash_map.node_ids, ids):
                        raise ValueError(f"{gpath}: its atoms do not make the first sample's grains again")
                    flash_ids = gid
                    index_of = np.full(max(int(gid.max()), int(atom_ids.max())) + 1, -1, dtype=np.int64)
                    index_of[gid] = np.arange(gid.size)
                node_fields = flash_map.fields(g, col)
                for col_name in GRAIN_COLUMNS:
                    ds[col_name][k] = node_fields[col_name]
                conducted[k] = np.bincount(flash_map.node, weights=g[:, col["f_conductedHeat"]], minlength=n)
                s_molten[k] = flash_map.molten
                frac = np.ones(n)
                solo = ~flash_map.molten
                frac[solo] = g[flash_map.first[solo], col["f_meltFraction"]]
                s_fraction[k] = frac
            elif g.shape[0] != n_atoms or not np.array_equal(gid, atom_ids):
                raise ValueError(f"{gpath}: atom count or ids changed (expected {n_atoms} atoms)")
            if flash:
                pass
            elif clumpmap:
                node_fields = clumpmap.fields(g, {c: i for i, c in enumerate(gcols)})
                cond = None if conducted is None else np.bincount(
                    clumpmap.node, weights=g[:, gcols.index("f_conductedHeat")], minlength=clumpmap.n)
                if clusters:                # the clusters' spheres among the clump map's nodes
                    for c_ in ("x", "y"):
                        sph[c_][k] = g[rows, gcols.index(c_)]
                    g2 = np.column_stack([node_fields[c] for c in GRAIN_COLUMNS])
                    node_fields = clusters.fields(g2, {DUMP_NAME.get(c, c): i for i, c in enumerate(GRAIN_COLUMNS)})
                    cond = None if cond is None else np.bincount(clusters.node, weights=cond, minlength=n)
                for col in GRAIN_COLUMNS:
                    ds[col][k] = node_fields[col]
                if cond is not None:
                    conducted[k] = cond
            elif clusters:
                for c_ in ("x", "y"):
                    sph[c_][k] = g[rows, gcols.index(c_)]
                node_fields = clusters.fields(g, {c: i for i, c in enumerate(gcols)})
                for col in GRAIN_COLUMNS:
                    ds[col][k] = node_fields[col]
            else:
                for col in GRAIN_COLUMNS:
                    ds[col][k] = g[:, gcols.index(DUMP_NAME.get(col, col))]
                if conducted is not None:
                    conducted[k] = g[:, gcols.index("f_conductedHeat")]
            _, _, cc = read_text_dump(cpath)
            cc = cc.reshape(-1, len(CONTACT_COLUMNS))
            fn_atoms = np.hypot(cc[:, 3], cc[:, 4])
            e_contacts[k] = 0.4 * float(np.sum(fn_atoms * cc[:, 9]))     # Hertz: 2/5 F_n delta
            if cc.shape[0]:
                max_overlap = max(max_overlap, float(cc[:, 9].max()))
            if flash and clumpmap:
                cc = flash_clumps.contacts(index_of, cc)
            elif flash:
                cc = flash_map.contacts(index_of, cc)
            elif clumpmap:
                cc = clumpmap.contacts(index_of, cc)
                if clusters:
                    cc = clusters.contacts(clump_index, cc, merge_all=False)
            elif clusters:
                cc = clusters.contacts(index_of, cc)
            i1 = cc[:, 0].astype(np.int64)
            i2 = cc[:, 1].astype(np.int64)
            fn_vec = cc[:, 3:5]
            ft_vec = cc[:, 6:8]
            fn = np.hypot(fn_vec[:, 0], fn_vec[:, 1])
            ft = np.hypot(ft_vec[:, 0], ft_vec[:, 1])
            t1, t2 = kinds[node_index[i1]], kinds[node_index[i2]]
            # contact kind: CONTACT_GRAINS (grain-grain), or the type of the wall touched
            kind = np.where((t1 == GRAIN) & (t2 == GRAIN), CONTACT_GRAINS, np.maximum(t1, t2))
            sliding = np.abs(ft - friction * fn) <= SLIDING_TOL * friction * fn
            for key, val in (("id1", i1), ("id2", i2), ("periodic", cc[:, 2].astype(np.int8)),
                             ("fn", fn), ("ft", ft), ("overlap", cc[:, 9]), ("cx", cc[:, 10]),
                             ("cy", cc[:, 11]), ("sliding", sliding), ("kind", kind.astype(np.int8))):
                parts[key].append(val)
            offsets.append(offsets[-1] + cc.shape[0])
        c.create_dataset("offsets", data=np.array(offsets, dtype=np.int64))
        for key, lst in parts.items():
            c.create_dataset(key, data=np.concatenate(lst) if lst else np.zeros(0),
                             compression="gzip", compression_opts=1)
        c.attrs["sliding_rule"] = f"| |F_t| - {friction} |F_n| | <= {SLIDING_TOL} * {friction} |F_n|"
        if flash:
            # /atoms/molten: molten by the end of the run (samples/molten: at each sample)
            a["molten"][...] = flash_map.molten
            f.attrs["melting_on_the_fly"] = 1
            if (shear_dir / "minerals.json").exists():
                # each grain's mineral (1-based into the names; 0: walls) and the table used
                mj = json.loads((shear_dir / "minerals.json").read_text())
                idx = np.zeros(n, dtype=np.int32)
                idx[np.searchsorted(ids, np.asarray(mj["grain_id"], dtype=np.int64))] = mj["mineral"]
                a.create_dataset("mineral", data=idx)
                f.attrs["minerals"] = json.dumps({"names": mj["names"], "table": mj["table"]})
    return {"samples": len(steps), "atoms": n, "melt_spheres": int(clusters.is_sphere.sum()) if clusters else 0,
            "contacts_stored": offsets[-1],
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
        #: the masses the DEM used (melt.density_scale on molten grains); older stores: mass
        self.dynamic_mass = a["dynamic_mass"][()] if "dynamic_mass" in a else self.mass
        # molten grains (their nodes put together from melt spheres); none in older stores
        self.molten = a["molten"][()] if "molten" in a else np.zeros(self.ids.size, dtype=bool)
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

    def contact_columns(self, keys) -> dict:
        """Whole columns of the contacts of every sample (rows offsets[k]:offsets[k + 1] are
        sample k's), one read each: for a loop over all samples that needs a few columns, far
        cheaper than ``contacts(k)`` per sample (every column, one compressed read each)."""
        return {key: self.f["contacts"][key][()] for key in keys}

    def time_s(self) -> np.ndarray:
        return self.steps * self.attrs["timestep_s"]
