"""Stage `shear`: the upper wall slides at V under constant normal stress, grain friction
and rolling resistance on (SPEC 1-2).  scene.json + packing.h5 -> shear/ (raw LIGGGHTS
output: wall series, grain and contact dumps, restart files; manifest.json last)."""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

from coupling import dem, geometry as geo, liggghts, stage
from coupling.scene import write_json


def run(args):
    scene = stage.load(args)
    s = dem.setup(scene)
    m, d = scene["material"], scene["dem"]
    out = Path(args.out)
    logs = out.parent / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    with h5py.File(args.packing) as f:
        atoms = {k: f[k][()] for k in ("id", "type", "x", "y", "radius", "mass")}
        attrs = dict(f.attrs)
    vol = 4.0 / 3.0 * np.pi * atoms["radius"] ** 3
    density = atoms["mass"] / vol
    thickness = attrs["thickness_m"]
    y_high = attrs["y_wall_top_m"] + 0.5 * thickness + 10 * s.d50
    with stage.atomic_dir(out) as work:
        (work / "restart").mkdir()
        geo.write_liggghts_data(work / "start.data", x=atoms["x"], y=atoms["y"], radius=atoms["radius"],
                                kind=atoms["type"], density=density, length=s.length,
                                y_low=attrs["y_low_m"], y_high=y_high, depth=s.slab,
                                title=f"{scene['name']} compacted")
        n_top = int(np.count_nonzero(atoms["type"] == geo.WALL_TOP))
        v = dem.material_vars(scene, friction=m["friction"], rolling=m["rolling_friction"],
                              wall_atom_mass=float(atoms["mass"][atoms["type"] == geo.WALL_TOP].mean()))
        v.update(datafile=work / "start.data", fy_atom=-s.normal_force / n_top, V=s.velocity,
                 nsteps=s.nsteps, nthermo=s.nthermo, nsample=s.nsample, nrestart=s.nrestart,
                 outdir=work)
        wall = liggghts.run("shear.in", v, logs / "shear.log", ranks=d["ranks"],
                            total_steps=s.nsteps, label="shear", project=True)
        write_json(work / "manifest.json", {
            "dem_steps": s.nsteps, "sample_every_steps": s.nsample, "thermo_every_steps": s.nthermo,
            "restart_every_steps": s.nrestart, "timestep_s": s.dt, "velocity_m_per_s": s.velocity,
            "normal_force_N": s.normal_force, "n_top_wall_atoms": n_top,
            "liggghts_vars": {k: str(val) for k, val in v.items()}, "ranks": d["ranks"]})
    rate = (atoms["id"].size * s.nsteps) / wall
    return {"dem_steps": s.nsteps, "dem_timestep_s": s.dt, "rayleigh_time_s": dem.rayleigh_time(scene),
            "particle_steps_per_s": round(rate)}


def add_args(p):
    p.add_argument("--packing", required=True, help="packing.h5 from the pack stage")
    p.add_argument("--out", required=True, help="folder of the raw LIGGGHTS output")


if __name__ == "__main__":
    sys.exit(stage.main("shear", run, description=__doc__, add_args=add_args))
