"""Stage `pack`: polydisperse grains between two rough walls, compacted without friction
under the normal stress (SPEC 1).  scene.json -> packing.h5 (+ pack.json, logs/pack.log)."""
from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np

from coupling import clumps, dem, geometry as geo, liggghts, material, stage
from coupling.scene import write_json

#: chunks between two restart files of the compaction: a pack of clumps runs for hours
#: (dryc_H90: several hundred chunks) and continues from its last restart when run again
RESTART_CHUNKS = 25
#: variables that may differ in a resumed compaction: paths, the chunk cap (a compaction
#: stopped at its cap continues when the cap is raised) and the resume's own
FREE_VARS = ("datafile", "dumpfile", "rigidfile", "restartdir", "maxchunks", "resume", "restartfile", "firstchunk")


def interrupted_pack(work: Path, variables: dict, clumped: bool):
    """An interrupted compaction of the same variables (``<work>.tmp`` or ``<work>.failed``
    holding restart files (with clumps, fix rigid's .rigid beside each), its run.json and the
    copies of the decks it read): (folder, last restart file, its step), or None."""
    for cand in stage.interrupted_folders(work, variables, FREE_VARS, needs=("decks/pack.in",)):
        restarts = [r for r in cand.glob("restart/pack.*.restart")
                    if r.stat().st_size > 0 and (not clumped or r.with_name(r.name + ".rigid").exists())]
        if restarts:
            last = max(restarts, key=lambda r: int(r.name.split(".")[1]))
            return cand, last, int(last.name.split(".")[1])
    return None


def atom_masses(lay: geo.Layout, density: float, slab: float, wall_mass_ratio: float) -> np.ndarray:
    """Per-atom masses (discs of the slab, ``coupling.material``): grains of the material,
    the atoms of each wall sharing a total of ``wall_mass_ratio`` times the grains' mass."""
    m = material.mass(lay.radius, slab, density)
    m_grains = m[lay.kind == geo.GRAIN].sum()
    for k in (geo.WALL_BOTTOM, geo.WALL_TOP):
        sel = lay.kind == k
        m[sel] = wall_mass_ratio * m_grains / sel.sum()
    return m


def measure(kind, y, radius, length, wall_radius):
    """Gouge thickness between the walls' mean surfaces and the solid (area) fraction."""
    y_bot = y[kind == geo.WALL_BOTTOM].mean() + wall_radius
    y_top = y[kind == geo.WALL_TOP].mean() - wall_radius
    h = y_top - y_bot
    area = np.pi * np.sum(radius[kind == geo.GRAIN] ** 2)
    return h, area / (length * h), y_bot, y_top


def run(args):
    scene = stage.load(args)
    s = dem.setup(scene)
    g, d = scene["geometry"], scene["dem"]
    um = dem.UM
    gr = scene.get("grains", {})
    units = None
    if gr.get("model") == "clumps":
        # clumped grains (issue 14): each grain's clump from the start, placed clear of the others
        units = clumps.unit_clumps(s.n_grains, spheres=gr["clump_spheres"], spread=gr["clump_spread"],
                                   sphere_ratio=gr["clump_sphere_ratio"], seed=gr["clump_seed"],
                                   aspect=gr.get("clump_aspect", 1.0), layout=gr.get("clump_layout", "polygon"),
                                   bend_deg=gr.get("clump_bend_deg", 0.0))
    lay = geo.initial_layout(
        n_grains=s.n_grains, length=s.length, d50=s.d50, ratio=g["dmax_over_dmin"],
        wall_diameter=g["wall_grain_diameter_um"] * um, wall_spacing=g["wall_spacing_um"] * um,
        amplitude=g["wall_amplitude_um"] * um, wavelength=g["wall_wavelength_um"] * um, seed=g["seed"],
        place_scale=None if units is None else np.array([clumps.bounding_radius(u) for u in units]))
    mass = atom_masses(lay, s.density, s.slab, d["wall_mass_ratio"])
    out = Path(args.out)
    logs = out.parent / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    work_path = out.parent / "pack_work"
    n_top = int(np.count_nonzero(lay.kind == geo.WALL_TOP))
    m_mean = float(np.mean(mass[lay.kind == geo.GRAIN]))
    vtol = d["pack_strain_rate_tol_per_s"] * g["thickness_um"] * um
    v = dem.material_vars(scene, friction=0.0, rolling=0.0,
                          wall_atom_mass=float(np.mean(mass[lay.kind == geo.WALL_TOP])), melt=units is not None)
    if units is not None:
        v.update(clumps.deck_vars("bodies.txt"))       # rigidfile: the work folder's, below
    # the grains' viscous damping controls the compaction: the wall is not damped
    chunk = d["pack_chunk_steps"]
    v.update(gamma_wall=0.0, fy_atom=-s.normal_force / n_top, gamma=m_mean / d["pack_damping_time_s"],
             chunk=chunk, maxchunks=d["pack_max_chunks"], vtol=vtol, nrestart=RESTART_CHUNKS * chunk)
    previous = interrupted_pack(work_path, v, clumped=units is not None)
    log = logs / "pack.log"
    with stage.atomic_dir(work_path, resume_from=previous[0] if previous else None) as work:
        v.update(datafile=work / "init.data", restartdir=work / "restart", dumpfile=work / "packed.dump")
        if units is not None:
            v.update(rigidfile=work / "bodies.txt")
        body = None
        if units is not None:
            grain_atoms = {"id": np.arange(1, lay.x.size + 1), "type": lay.kind, "x": lay.x, "y": lay.y,
                           "radius": lay.radius, "mass": mass}
            body, bodies = clumps.clump_packing(grain_atoms, units=units)
        if previous:
            first = previous[2] // chunk + 1
            if first > d["pack_max_chunks"]:
                raise stage.StageError(
                    f"the interrupted compaction in {previous[0]} is at chunk {first - 1}, the cap dem.pack_max_chunks "
                    f"= {d['pack_max_chunks']}: raise the cap (above {first - 1}) to continue it")
            restart = work / "restart" / previous[1].name        # the folder is now the work folder
            v.update(resume=1, restartfile=restart, firstchunk=first)
            if units is not None:        # the bodies as the restart left them (fix rigid wrote them beside it)
                v.update(rigidfile=restart.with_name(restart.name + ".rigid"))
            if log.exists():             # the earlier invocations' logs are kept beside
                n = len(list(logs.glob("pack.until*.log")))
                log.rename(logs / f"pack.until{previous[2]}{f'.{n}' if n else ''}.log")
            print(f"[pack] resuming the interrupted compaction at chunk {first} (step {previous[2]})",
                  file=sys.stderr, flush=True)
        else:
            (work / "restart").mkdir()
            write_json(work / stage.RUN_FILE, stage.run_record(v, FREE_VARS))
            if units is None:
                geo.write_liggghts_data(work / "init.data", x=lay.x, y=lay.y, radius=lay.radius, kind=lay.kind,
                                        mass=mass, length=s.length, y_low=lay.y_low, y_high=lay.y_high,
                                        depth=s.slab, title=f"{scene['name']} initial")
            else:
                geo.write_liggghts_data(work / "init.data", ids=body["id"], x=body["x"], y=body["y"],
                                        radius=body["radius"], kind=body["type"], mass=body["mass"],
                                        length=s.length, y_low=lay.y_low, y_high=lay.y_high, depth=s.slab,
                                        title=f"{scene['name']} initial, clumps",
                                        atom_style=dem.MELT_ATOM_STYLE, molecule=body["molecule"])
                (work / "bodies.txt").write_text(clumps.infile_text(bodies))
        clock = liggghts.RunClock(work / "clock.json")        # the compaction's time over its invocations
        # (a resumed compaction of clumps takes the project's fix clump/resume: build/gouge-liggghts)
        liggghts.run("pack.in", v, log, ranks=d["ranks"], total_steps=chunk * d["pack_max_chunks"], label="pack",
                     cwd=work, resume=previous is not None, clock=clock, project=bool(previous) and units is not None)
        done = re.search(r"^PACK converged after chunk (\d+)", liggghts.read_log(log), re.M)
        if done is None:
            raise stage.StageError(
                f"compaction did not converge in dem.pack_max_chunks = {d['pack_max_chunks']} chunks of "
                f"{d['pack_chunk_steps']} steps (|v_y| / H of the upper wall above "
                f"dem.pack_strain_rate_tol_per_s = {d['pack_strain_rate_tol_per_s']:g}); see {log}. Raised, the cap "
                f"lets the compaction go on from its last restart (every {RESTART_CHUNKS} chunks)\n"
                + liggghts.tail(log, 12))
        chunks = int(done.group(1))
        liggghts_s, invocations = clock.total_s(), len(clock.entries())
        step, cols, a = dem.read_text_dump(work / "packed.dump")
        a = a[np.argsort(a[:, cols.index("id")])]
        col = {c: a[:, i] for i, c in enumerate(cols)}
        kind = col["type"].astype(int)
        held = col["mass"]
        if body is not None:
            mass = body["mass"][np.argsort(body["id"])]
        if not np.allclose(held, mass, rtol=1e-12, atol=0):
            bad = int(np.argmax(np.abs(held / mass - 1)))
            raise stage.StageError(
                f"LIGGGHTS holds other masses than the slab convention ({material.MASS_CONVENTION}): atom "
                f"{bad + 1} has {held[bad]:.6g} kg, expected {mass[bad]:.6g} kg (data file {work / 'init.data'})")
        rw = g["wall_grain_diameter_um"] * um / 2
        h, phi, y_bot, y_top = measure(kind, col["y"], col["radius"], s.length, rw)
        if body is None:
            n_kept = int((kind == geo.GRAIN).sum())
        else:
            # clumps: the grains' area is their discs' (a clump has its disc's area)
            phi = float(np.sum(np.pi * np.array([b["radius"] for b in bodies]) ** 2) / (s.length * h))
            # every sphere kept (LIGGGHTS stops on a lost atom): every grain
            n_kept = len(bodies) if np.array_equal(np.sort(body["id"]), col["id"].astype(int)) else -1
        if n_kept != s.n_grains:
            raise stage.StageError(f"grains lost in compaction: {n_kept} of {s.n_grains}")
        with stage.atomic_file(out) as tmp, h5py.File(tmp, "w") as f:
            for name in ("id", "type", "x", "y", "radius", "mass"):
                f.create_dataset(name, data=col[name].astype(int) if name in ("id", "type") else col[name])
            if body is not None:
                # the clumps: each sphere's grain (molecule) and centroid weight, each grain's
                # disc radius, mass and inertia (the union's, uniform density)
                order = np.argsort(body["id"])
                f.create_dataset("molecule", data=body["molecule"][order])
                f.create_dataset("weight", data=body["weight"][order])
                cg = f.create_group("clumps")
                for key in ("grain", "radius", "mass", "izz"):
                    cg.create_dataset(key, data=np.array([b[key] for b in bodies]))
                cg.attrs.update({k: gr[k] for k in ("clump_spheres", "clump_spread", "clump_sphere_ratio",
                                                    "clump_seed")})
            f.attrs.update(length_m=s.length, y_low_m=lay.y_low, slab_thickness_m=s.slab,
                           n_grains=s.n_grains, solid_fraction=phi, thickness_m=h,
                           y_wall_bottom_m=y_bot, y_wall_top_m=y_top, steps=step,
                           units="SI", mass_convention=material.MASS_CONVENTION,
                           convention=material.MASS_CONVENTION_DOC)
        shutil.rmtree(work / "restart")             # the packing written: its restart files are of no more use
    return {"grains": s.n_grains, "solid_fraction_compacted": round(float(phi), 4),
            "thickness_um": round(h / um, 3), "pack_steps": int(step), "pack_chunks": chunks,
            "pack_liggghts_s": round(liggghts_s, 3), "pack_invocations": invocations}


def add_args(p):
    p.add_argument("--out", required=True, help="packing file to write (HDF5)")


if __name__ == "__main__":
    sys.exit(stage.main("pack", run, description=__doc__, add_args=add_args))
