"""Stage `shear`: the upper wall slides at V under constant normal stress, grain friction
and rolling resistance on (SPEC 1-2); with melt.fraction > 0, that share of the grains of
the central layer is molten first (SPEC 6: each replaced by a cluster of melt spheres).
scene.json + packing.h5 -> shear/ (raw LIGGGHTS output: wall series, grain and contact
dumps, restart files, the melt's topology.txt and clusters.json; manifest.json last)."""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

from coupling import atomtypes, clumps, dem, geometry as geo, liggghts, material, melt, minerals as mn, stage
from coupling.scene import read_json, step_factor, write_json
from coupling.store import WALL_COLUMNS


#: a run begun at a larger step (flash.timestep_before_melt_s): which part it is in
PHASE_FILE = "phase.json"
PATH_VARS = ("datafile", "outdir", "topology", "rigidfile")
#: how the ranks share the work, not what the run does: not compared when a run resumes (a run
#: begun on one rank resumes on two, a run begun before the balance existed resumes with it)
PARALLEL_VARS = ("balance",)
#: on several ranks, fix balance/slabs looks at the slabs' loads every so many steps
BALANCE_EVERY_STEPS = 1000


def interrupted_run(out: Path, variables: dict):
    """An interrupted run of the same parameters (``<out>.failed`` or ``<out>.tmp`` with
    restart files, the same LIGGGHTS variables and the copies of the decks it read, which
    the resumed run reads too; folders of versions without those copies, e.g. of the
    sphere-mass runs, are not resumed): (folder, restart file, its step)."""
    for cand in stage.interrupted_folders(out, variables, PATH_VARS + PARALLEL_VARS,
                                          needs=("wall.txt", "decks/shear.in", "decks/common.in")):
        smap = step_map(cand)
        restarts = sorted(cand.glob("restart/shear.*.restart"), key=lambda p: smap(int(p.name.split(".")[1])))
        if restarts:
            return cand, restarts[-1], smap(int(restarts[-1].name.split(".")[1]))
    return None


def step_map(folder: Path) -> dem.StepMap:
    """The steps of the run in ``folder`` in steps of dem.timestep_s (the identity but after
    the part of a run at flash.timestep_before_melt_s)."""
    f = folder / PHASE_FILE
    return dem.StepMap.of(read_json(f).get("map")) if f.exists() else dem.StepMap()


def resume_position(folder: Path, step: int, s) -> str:
    """Where an interrupted run resumes, in its own part's steps (part 1 of a flash run counts
    steps of k x dem.timestep_s) and in slip."""
    state = read_json(folder / PHASE_FILE) if (folder / PHASE_FILE).exists() else {}
    k = int(state.get("factor", 1)) if state.get("part") == 1 else 1
    where = f"step {step} of {s.nsteps // k}" + (f" at {k} x the step (before the first melt)" if k > 1 else "")
    return f"{where}, slip {step * k * s.dt * s.velocity * 1e6:.6g} of {s.slip * 1e6:.6g} um"


def truncate_after(folder: Path, step: int, smap: dem.StepMap = dem.StepMap()) -> np.ndarray:
    """Drop every output of the interrupted run after ``step`` (steps of ``smap``); return the
    wall row at it."""
    wall = np.loadtxt(folder / "wall.txt", ndmin=2)
    keep = smap(wall[:, 0]) <= step
    if not np.any(smap(wall[keep, 0]) == step):
        raise stage.StageError(f"{folder}: no wall row at the restart step {step}")
    with open(folder / "wall.txt") as fh:
        header = [ln for ln in fh if ln.startswith("#")][:1]
    np.savetxt(folder / "wall.txt", wall[keep], fmt="%.15g", header=header[0][2:].strip() if header else "")
    if (folder / "flash.txt").exists():          # melting on the fly's series, likewise
        lines = (folder / "flash.txt").read_text().splitlines(keepends=True)
        (folder / "flash.txt").write_text("".join(ln for ln in lines if ln.startswith("#") or not ln.strip()
                                                  or smap(int(ln.split()[0])) <= step))
    for pattern in ("grains.*.dump", "contacts.*.dump", "restart/shear.*.restart", "restart/shear.*.restart.rigid"):
        for p in folder.glob(pattern):
            if smap(int(p.name.split(".")[1])) > step:
                p.unlink()
    return wall[keep][-1]


def resume_vars(restart: Path, row: np.ndarray, clumped: bool = False) -> dict:
    """The deck variables of a run resumed from ``restart``, whose wall row is ``row``: the
    heat fix's totals restart at zero, so the deck's offsets carry them on.  ``clumped``: the
    bodies as the restart left them (the .rigid file fix rigid wrote beside it), and the
    kinetic-energy factor of their count (fix rigid's scalar counts 3 degrees of freedom per
    body; melting on the fly leaves out the bodies it retired)."""
    col = {name: float(row[i]) if i < len(row) else 0.0 for i, name in enumerate(WALL_COLUMNS)}
    out = {"resume": 1, "restartfile": restart, "wallmode": "append",
           "wc0": col["W_slide_J"], "wr0": col["W_roll_J"], "wk0": col["W_contacts_J"], "wd0": col["W_damp_J"],
           "wa0": col["W_dissipated_J"], "wm0": col["W_melt_contacts_J"], "qv0": col["Q_dashpot_J"]}
    if clumped:
        rigid = Path(f"{restart}.rigid")
        out.update(rigidfile=rigid, kefactor=repr(clumps.kinetic_energy_factor(clumps.rigid_file_bodies(rigid))))
    return out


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
        clumped = "clumps" in f
        if clumped:
            atoms.update(molecule=f["molecule"][()], weight=f["weight"][()])
            bodies = {k: f["clumps"][k][()] for k in ("grain", "radius", "mass", "izz")}
    model = scene.get("grains", {}).get("model", "round")
    if clumped != (model == "clumps"):
        raise stage.StageError(f"{args.packing}: a packing of {'clumped' if clumped else 'round'} grains, but the "
                               f"scene's grains.model is '{model}'")
    clusters = []
    if scene["melt"]["fraction"] > 0:
        y_centre = 0.5 * (attrs["y_wall_bottom_m"] + attrs["y_wall_top_m"])
        if clumped:
            # a molten grain's cluster replaces its whole clump: the lattice fills the clump's outline
            view = clumps.grain_view(atoms, bodies, s.length)
            molten = melt.choose_molten(view, y_centre, scene)
            melted, clusters = melt.melt_packing(view, molten, scene, s.slab, first_tag=int(atoms["id"].max()) + 1,
                                                 shapes=clumps.outlines(atoms, molten, s.length))
            atoms, bodies = clumps.replace_molten(atoms, bodies, melted, clusters)
        else:
            molten = melt.choose_molten(atoms, y_centre, scene)
            atoms, clusters = melt.melt_packing(atoms, molten, scene, s.slab)
        print(f"[shear] {len(clusters)} molten grains ({scene['melt']['fraction']:.0%} of the central "
              f"{scene['melt']['layer_um']:g} um), {sum(len(c.tags) for c in clusters)} melt spheres",
              file=sys.stderr, flush=True)
    fl = scene.get("flash")
    flash = bool(fl and fl["melting"])
    thickness = attrs["thickness_m"]
    y_high = attrs["y_wall_top_m"] + 0.5 * thickness + 10 * s.d50
    n_top = int(np.count_nonzero(atoms["type"] == geo.WALL_TOP))
    v = dem.material_vars(scene, friction=m["friction"], rolling=m["rolling_friction"],
                          wall_atom_mass=float(atoms["mass"][atoms["type"] == geo.WALL_TOP].mean()),
                          melt=bool(clusters) or flash)
    v.update(fy_atom=-s.normal_force / n_top, V=s.velocity, nsteps=s.nsteps, nthermo=s.nthermo,
             nsample=s.nsample, nrestart=s.nrestart, melttype=atomtypes.MELT, melt=int(bool(clusters) or flash),
             balance=BALANCE_EVERY_STEPS if d["ranks"] > 1 else 0)
    ir = scene.get("inrun")
    if ir and ir["conduction"]:
        # heat conducted in the run (fix heat/friction 'conduct'): the run at V_DEM stands for
        # ir.velocity by scaling the conduction time, the heat per unit slip unchanged
        k_c = ir["k_c_W_per_K"]
        if k_c == 0.0:                       # the calibrated value (validate gave the file)
            if not args.kc:
                raise stage.StageError("inrun.k_c_W_per_K = 0 asks for the calibrated k_c, but no --kc "
                                       "kc_calibration.json was given")
            k_c = float(read_json(args.kc)["k_c_W_per_K"])
        v.update(kc=k_c, cpv=material.specific_heat(scene["material"]),
                 t0v=scene["material"]["initial_temperature_K"],
                 tscale=s.velocity / (ir["velocity_m_per_s"] or s.velocity))
        if ir.get("rock", "fixed") == "chain":
            v.update(heatopts=f"chain bottom {CHAIN_FILE} chain top {CHAIN_FILE}")
        if clumped:                          # each clump one thermal node (common.in's group)
            v.update(heatopts=(v.get("heatopts", "") + " bodies clumped").strip())
    grain_minerals = None
    if flash and fl.get("minerals"):
        # every grain a mineral at random by fraction: its mass from its mineral's density
        table = mn.load_table(fl["mineral_table"] or None)
        grains = np.nonzero(atoms["type"] == atomtypes.GRAIN)[0]
        index = mn.assign(atoms["id"][grains], fl["minerals"], fl["mineral_fractions"], fl["mineral_seed"])
        rho = np.array([table[n]["density_kg_m3"] for n in fl["minerals"]])
        atoms["mass"] = atoms["mass"].astype(float).copy()
        atoms["mass"][grains] *= rho[index - 1] / scene["material"]["density_kg_m3"]
        grain_minerals = (atoms["id"][grains], index, table)
        v.update(heatopts=(v.get("heatopts", "") + f" minerals {MINERALS_FILE}").strip())
    if flash:
        v.update(flash_vars(scene, s.slab, v.get("heatopts", ""), clumped=clumped))
    if clumped:
        v.update(clumps.deck_vars("bodies.txt"), atomstyle=dem.MELT_ATOM_STYLE, wallkeep=1,
                 kefactor=repr(clumps.kinetic_energy_factor(bodies["grain"].size)))
    previous = interrupted_run(out, v) if args.resume else None
    with stage.atomic_dir(out, resume_from=previous[0] if previous else None) as work:
        (work / "restart").mkdir(exist_ok=True)
        # the run's wall-clock over its invocations (a run resumed in a later session)
        clock = liggghts.RunClock(work / CLOCK_FILE)
        earlier_s, clock_known = clock.total_s(), previous is None or (work / CLOCK_FILE).exists()
        v.update(datafile=work / "start.data", outdir=work)
        if grain_minerals is not None:
            ids_m, index_m, table_m = grain_minerals
            (work / MINERALS_FILE).write_text(mn.file_text(table_m, fl["minerals"], ids_m, index_m, scene["material"]))
            write_json(work / "minerals.json", {"names": fl["minerals"], "grain_id": ids_m.tolist(),
                                                "mineral": index_m.tolist(),
                                                "table": {n: table_m[n] for n in fl["minerals"]}})
        if "chain" in v.get("heatopts", ""):
            # the deck names the file relative to the run's folder (its working directory)
            (work / CHAIN_FILE).write_text(chain_text(scene, s.slab, s.length, s.slip))
        if clusters or flash:
            v.update(topology=work / "topology.txt")
            if not previous:
                melt.write_topology(work / "topology.txt", clusters)
                if clusters:
                    write_json(work / "clusters.json", melt.cluster_table(clusters, scene["melt"]["density_scale"]))
        if clumped:
            write_clumps(work, atoms, bodies, s.length)
        if previous:
            row = truncate_after(work, previous[2], step_map(work))
            v.update(resume_vars(work / "restart" / previous[1].name, row, clumped))
            print(f"[shear] resuming the interrupted run at {resume_position(work, previous[2], s)}",
                  file=sys.stderr, flush=True)
        else:
            write_json(work / stage.RUN_FILE, stage.run_record(v, PATH_VARS + PARALLEL_VARS))
        geo.write_liggghts_data(work / "start.data", ids=atoms["id"], x=atoms["x"], y=atoms["y"], radius=atoms["radius"],
                                kind=atoms["type"], mass=atoms["mass"], length=s.length,
                                y_low=attrs["y_low_m"], y_high=y_high, depth=s.slab,
                                title=f"{scene['name']} compacted",
                                **({"atom_style": dem.MELT_ATOM_STYLE, "molecule": atoms["molecule"]} if clumped else
                                   {"atom_style": dem.MELT_ATOM_STYLE, "molecule": melt.molecule_ids(atoms, clusters)}
                                   if clusters or flash else {}))
        k = step_factor(scene)
        if k > 1:
            if previous:
                v.update(restartstep=previous[2])
            wall, native_steps, smap = run_phases(work, v, s, d["ranks"], logs, k, clock)
        else:
            wall = liggghts.run("shear.in", v, logs / "shear.log", ranks=d["ranks"],
                                total_steps=s.nsteps, label="shear", project=True, cwd=work,
                                resume=previous is not None, clock=clock)
            native_steps, smap = s.nsteps, dem.StepMap()
        wall, invocations = clock.total_s(), len(clock.entries())
        write_json(work / "manifest.json", {
            "dem_steps": s.nsteps, "sample_every_steps": s.nsample, "thermo_every_steps": s.nthermo,
            "restart_every_steps": s.nrestart, "timestep_s": s.dt, "velocity_m_per_s": s.velocity,
            "normal_force_N": s.normal_force, "n_top_wall_atoms": n_top,
            "liggghts_vars": {k: str(val) for k, val in v.items()}, "ranks": d["ranks"],
            "mass_convention": str(attrs.get("mass_convention", material.LEGACY_MASS_CONVENTION)),
            "step_map": smap.record(), "liggghts_steps": native_steps})
    rate = (atoms["id"].size * native_steps) / wall
    info = {"dem_steps": s.nsteps, "dem_timestep_s": s.dt, "rayleigh_time_s": dem.rayleigh_time(scene),
            "particle_steps_per_s": round(rate), "wall_clock_earlier_s": earlier_s,
            "liggghts_invocations": invocations}
    if not clock_known:
        info["wall_clock_incomplete"] = ("the run was resumed from one begun before the shear stage kept its clock: "
                                         "wall_clock_s and particle_steps_per_s count the invocations since")
    if smap.factor > 1:
        info.update(steps_before_melt_step=smap.upto, timestep_before_melt_s=s.dt * smap.factor,
                    slip_at_melt_step_um=round(smap(smap.upto) * s.dt * s.velocity * 1e6, 4), liggghts_steps=native_steps)
    return info


def run_phases(work: Path, v: dict, s, ranks: int, logs: Path, k: int, clock=None):
    """A flash run begun at k x the step (flash.timestep_before_melt_s, the solid grains' step).

    Part 1 goes at k x dem.timestep_s, without conversions, in chunks of one restart interval
    (deck variable phase1) and stops after the chunk in which a grain has taken all its latent
    heat.  That chunk is dropped and part 2 resumes from its start at dem.timestep_s, the step
    count reset to what it is in those steps (common.in's restartstep), conversions on.
    phase.json in the run's folder says which part the run is in and how its steps map to
    steps of dem.timestep_s (dem.StepMap): an interrupted run resumes in its part (the caller
    resumes part 2 from its restart like any run) and the store reads one step count.
    Returns (wall-clock s, LIGGGHTS steps run in all, the map)."""
    state = read_json(work / PHASE_FILE) if (work / PHASE_FILE).exists() else {"factor": k, "part": 1}
    n_all, n_chunk = s.nsteps // k, s.nrestart // k
    seconds, switched = 0.0, False
    if state["part"] == 1:
        write_json(work / PHASE_FILE, state)
        v1 = {key: val for key, val in v.items() if key != "restartstep"}       # part 1 counts its own steps
        v1.update(phase1=1, dt=s.dt * k, nsteps=n_all, nsample=s.nsample // k, nthermo=s.nthermo // k,
                  nrestart=n_chunk, meltopts="thermal")
        seconds += liggghts.run("shear.in", v1, logs / "shear_part1.log", ranks=ranks, total_steps=n_all,
                                label=f"shear at {k} x the step until a grain melts", project=True, cwd=work,
                                resume=v.get("resume") == 1, clock=clock)
        last = int(np.loadtxt(work / "wall.txt", ndmin=2)[-1, 0])
        if last >= n_all:                 # no grain melted: the whole run at the larger step
            state = {"factor": k, "part": "done", "map": dem.StepMap(k, n_all).record()}
            write_json(work / PHASE_FILE, state)
            return seconds, n_all, dem.StepMap(k, n_all)
        n1 = (last - 1) // n_chunk * n_chunk          # the start of the chunk that ended at `last`
        # the chunk dropped first (part 1's steps still), then the map written: a run stopped
        # in between runs that chunk at the larger step again
        row = truncate_after(work, n1) if n1 > 0 else None
        state = {"factor": k, "part": 2, "map": dem.StepMap(k, n1).record(), "part1_steps": n1}
        write_json(work / PHASE_FILE, state)
        switched = True
        print(f"[shear] a grain has taken all its latent heat by step {last} at {k} x the step: from step {n1} "
              f"(slip {n1 * k * s.dt * s.velocity * 1e6:.4g} um) the run goes at {s.dt:g} s", file=sys.stderr, flush=True)
    smap = dem.StepMap.of(state["map"])
    if state["part"] == "done":
        return seconds, smap.upto, smap
    n1 = state["part1_steps"]
    if switched and n1 == 0:              # the first chunk: part 2 from the start (no restart at step 0)
        for pattern in ("grains.*.dump", "contacts.*.dump", "restart/shear.*.restart"):
            for f in work.glob(pattern):
                f.unlink()
        for name in ("wall.txt", "flash.txt"):
            (work / name).unlink(missing_ok=True)
        v2 = {key: val for key, val in v.items() if key != "restartstep"}
    elif switched:                        # from the restart at the chunk's start
        v2 = dict(v, **resume_vars(work / "restart" / f"shear.{n1}.restart", row, v.get("clumps") == 1),
                  restartstep=smap(n1))
    else:                                 # part 2 interrupted: the caller resumed it from its last restart
        v2 = v
    if n1 > 0:
        # the samples at part 2's first step are written again by its set-up, in its own steps
        for prefix in ("grains", "contacts"):
            (work / f"{prefix}.{n1}.dump").unlink(missing_ok=True)
    seconds += liggghts.run("shear.in", v2, logs / "shear.log", ranks=ranks, total_steps=s.nsteps,
                            label="shear", project=True, cwd=work, resume=True, clock=clock)
    return seconds, n1 + (s.nsteps - smap(n1)), smap


def write_clumps(work: Path, atoms: dict, bodies: dict, length: float) -> None:
    """The clumps of a clumped packing: fix rigid's infile (bodies.txt: each body's mass,
    centroid and inertia; the centroid from its spheres' centres across the periodic
    boundary) and clumps.json for the store (each sphere's grain and centroid weight, each
    grain's disc radius and mass).  The spheres' centres are written unwrapped about their
    body (read_data wraps them and sets their image flags), so that fix rigid finds each
    body whole."""
    ids, cx, cy, grain, _, x = clumps.about_centres(atoms, length)
    if not np.array_equal(ids, np.sort(bodies["grain"])):
        raise stage.StageError("the packing's clumps and its spheres' molecule ids disagree")
    order = np.argsort(bodies["grain"])
    rows = [{"grain": int(g), "mass": float(m), "x": float(x), "y": float(y), "izz": float(i)}
            for g, m, x, y, i in zip(ids, bodies["mass"][order], cx, cy, bodies["izz"][order])]
    (work / "bodies.txt").write_text(clumps.infile_text(rows))
    # the spheres unwrapped about their body's centroid
    atoms["x"] = atoms["x"].astype(float).copy()
    atoms["x"][grain] = x
    write_json(work / "clumps.json", {
        "sphere_id": atoms["id"][grain].tolist(), "grain_id": atoms["molecule"][grain].tolist(),
        "weight": atoms["weight"][grain].tolist(), "body_grain_id": ids.tolist(),
        "grain_radius_m": bodies["radius"][order].tolist(), "grain_mass_kg": bodies["mass"][order].tolist()})


#: the wall rock's chain (inrun.rock = "chain"), written in the run's folder
CHAIN_FILE = "chain.txt"
CLOCK_FILE = "clock.json"  # the run's wall-clock over its invocations (liggghts.RunClock)
#: the grains' minerals (flash.minerals), likewise
MINERALS_FILE = "minerals.txt"


def chain_text(scene: dict, slab: float, length: float, slip: float) -> str:
    """The file of fix heat/friction's 'chain': the second pass's 1D rock chain
    (fem.coupled.chain_operators, per-slab k and rho c_p as fem.rock_pass.build_rocks) under a
    wall of the run's length, deep enough for the run's physical duration (slip / the
    physical velocity) by [rock] depth_factor, far boundary at the initial temperature."""
    from fem.coupled import chain_operators
    rk, mat = scene["rock"], scene["material"]
    v_phys = scene["inrun"]["velocity_m_per_s"] or scene["loading"]["velocity_m_per_s"]
    depth = rk["depth_um"] * 1e-6 or rk["depth_factor"] * float(np.sqrt(mat["diffusivity_m2_per_s"] * slip / v_phys))
    h_i = rk["h_interface_d50"] * scene["geometry"]["d50_um"] * 1e-6
    ops = chain_operators(length=length, depth=depth, h_interface=h_i, h_far=max(rk["h_far_um"] * 1e-6, h_i),
                          conductivity=mat["conductivity_W_per_mK"] * slab, rho_cp=material.rho_cp(mat) * slab,
                          t_far=mat["initial_temperature_K"], growth=rk["chain_growth"])
    n = ops.M.size
    g = -np.r_[ops.K.diagonal(1), ops.K_far.toarray()[-1, 0]]   # node i to i + 1, the last to the far boundary
    return (f"gouge-melt chain 1\nnodes {n}\nt_far {ops.t_far!r}\n"
            + "".join(f"{c!r} {k!r}\n" for c, k in zip(ops.M, g)))


def flash_vars(scene: dict, slab: float, heatopts: str = "", clumped: bool = False) -> dict:
    """The deck variables of melting on the fly ([flash]): fix melt/cluster's 'thermal convert'
    (the [melt] model's lattice and coefficients, the bond dashpots those of
    melt.lattice_viscosity_Pa_s; ``clumped``: the bodies of fix rigid/clumps 'integ' melt, each
    a cluster in its clump's outline, integrated in group meltc) and 'vft' (the dashpots x
    eta(T) / flash.vft_reference_Pa_s, updated every VFT_EVERY steps) and fix heat/friction's
    'melt_at'."""
    fl, mt = scene["flash"], scene["melt"]
    coef = melt.scene_coefficients(scene, slab)
    spacing = melt.lattice_spacing(scene)
    opts = (f"thermal convert {atomtypes.GRAIN} {atomtypes.MELT} melt {spacing!r} "
            f"{0.5 * spacing * mt['contact_radius_factor']!r} {coef.k!r} {coef.c!r} {coef.kappa!r} "
            f"every {fl['convert_every_steps']}")
    if clumped:
        opts += " clumps integ meltc"
    if fl["viscosity"] == "vft":
        opts += f" vft {fl['vft_A']!r} {fl['vft_B_K']!r} {fl['vft_C_K']!r} {fl['vft_reference_Pa_s']!r} every {VFT_EVERY}"
    return {"flash": 1, "meltopts": opts,
            "heatopts": (heatopts + f" melt_at {fl['melting_point_K']!r} {fl['latent_heat_J_per_kg']!r}").strip()}


#: steps between two updates of the clusters' dashpots from their temperatures
VFT_EVERY = 10


def add_args(p):
    p.add_argument("--packing", required=True, help="packing.h5 from the pack stage")
    p.add_argument("--no-resume", dest="resume", action="store_false",
                   help="start afresh even if an interrupted run of the same parameters has restart files")
    p.add_argument("--out", required=True, help="folder of the raw LIGGGHTS output")
    p.add_argument("--kc", help="kc_calibration.json: k_c of the conduction in the run ([inrun] k_c_W_per_K = 0)")


if __name__ == "__main__":
    sys.exit(stage.main("shear", run, description=__doc__, add_args=add_args))
