"""Stage `thermal_rock` (SPEC 5): the second thermal pass of the source scene's DEM run with
the wall rock: grains touching a wall exchange heat with the rock surface at their contact
points, the upper rock moving with the upper wall.  The rock is the 2D gmsh + dolfinx mesh
(rock.boundary = "fem") or the reference study's 1D chain ("chain"); the same samples are
run with the other boundaries of rock.compare (walls held at 300 K: "fixed") for comparison.
It also reports the verification of the rock operators the passes use (fem/verify.py: the
lumped P1 rock of fem.coupled against the erfc and ierfc half-space solutions).

Independent file targets (``pass_files(scene)`` lists the passes), so that make runs them
side by side:

    thermal_rock pass --scene S --store SRC/store.h5 --kc KC --boundary B --velocity V --out rock/B_V<V>.h5
    thermal_rock verify --scene S --out rock/verify.json
    thermal_rock gather --scene S --store SRC/store.h5 --verify rock/verify.json --passes rock/*.h5 --out thermal_rock.h5

(paths relative to results/<scene>/).  gather writes thermal_rock.h5 + thermal_rock.json +
figures/ + rock_lower/upper.xdmf.  Without a subcommand (``--scene --store --kc --out``) the
stage runs every pass, the verification and the gather in one process."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import h5py
import numpy as np
# VTK (pyvista's wheel) must be loaded before dolfinx: the other order crashes VTK's
# std::regex (two C++ runtimes' string ABIs) when it draws a scalar bar
import pyvista  # noqa: F401

from coupling import stage, thermal
from coupling.geometry import WALL_BOTTOM, WALL_TOP
from coupling.material import specific_heat
from coupling.network import contact_conductance
from coupling.scene import read_json, write_json
from coupling.stage import StageError
from coupling.store import Store

UM = 1e-6
ROCK_DIR = "rock"                 # pass files and verify.json, under results/<scene>/
VERIFY_FILE = f"{ROCK_DIR}/verify.json"


def boundaries(scene: dict) -> list[str]:
    """The main boundary first, then the others of rock.compare."""
    rk = scene["rock"]
    return [rk["boundary"]] + [b for b in rk["compare"] if b != rk["boundary"]]


def pass_files(scene: dict) -> list[tuple[str, float, str]]:
    """(boundary, velocity, file relative to results/<scene>/) of every independent pass."""
    return [(b, float(V), f"{ROCK_DIR}/{b}_V{float(V):g}.h5")
            for V in scene["thermal"]["velocities_m_per_s"] for b in boundaries(scene)]


def _k_c(scene: dict, kc_path) -> float:
    """The scene's k_c, or (network.k_c_W_per_K = 0) that of the kc_calibration file."""
    return contact_conductance(scene["network"], kc_path)


def _load_samples(store_path) -> tuple:
    """The network samples (with wall contact points) and the store's slab, d50, length."""
    t1 = time.time()
    with Store(store_path) as st:
        ns = thermal.load_samples(st, points=True)
        dims = {"slab": float(st.attrs["slab_thickness_m"]), "d50": float(st.attrs["d50_m"]),
                "length": float(st.attrs["length_m"])}
    print(f"[thermal_rock] {len(ns.slip)} samples of {store_path} read in {time.time() - t1:.1f} s",
          file=sys.stderr, flush=True)
    return ns, dims


def _geometry(store_path, scene: dict) -> dict:
    """What gather needs from the store: gouge and wall heights, slices, final grain x, y, r."""
    with Store(store_path) as st:
        d50 = float(st.attrs["d50_m"])
        y_all = st.field("y")
        r = st.radius
        bot, top = st.type == WALL_BOTTOM, st.type == WALL_TOP
        geo = {"slab": float(st.attrs["slab_thickness_m"]), "d50": d50, "length": float(st.attrs["length_m"]),
               "y_bot": float(y_all[:, bot].mean() + r[bot].mean()),
               "y_top": float(y_all[-1, top].mean() - r[top].mean()),
               "y_wall_bot": float(y_all[:, bot].mean()), "y_wall_top": float(y_all[-1, top].mean()),
               "x_last": st.sample(st.steps.size - 1, "x")["x"][st.grains], "y_last": y_all[-1][st.grains],
               "r_g": r[st.grains], "samples": int(st.steps.size)}
    dy = scene["analysis"]["slice_thickness_d50"] * d50
    geo["edges"] = geo["y_bot"] + dy * np.arange(int(np.ceil((geo["y_top"] - geo["y_bot"]) / dy)) + 1)
    return geo


# -- one pass ---------------------------------------------------------------------------------
def _check_pass(scene: dict, boundary: str, velocity: float) -> float:
    """The scene's own value of ``velocity`` if (boundary, velocity) is one of its passes."""
    known = boundaries(scene)
    if boundary not in known:
        raise StageError(f"boundary {boundary!r} is not one of this scene's {known}")
    for v in scene["thermal"]["velocities_m_per_s"]:
        if np.isclose(velocity, v, rtol=1e-12, atol=0):
            return float(v)
    raise StageError(f"velocity {velocity:g} m/s is not one of this scene's {scene['thermal']['velocities_m_per_s']}")


def one_pass(scene: dict, ns, dims: dict, *, k_c: float, boundary: str, velocity: float, out: Path,
             t_start: float | None = None) -> dict:
    """One boundary at one velocity -> ``out`` (HDF5): final grain (and rock) temperatures, those
    at the report slips, the energy terms and the pass's own wall-clock (from ``t_start``,
    default now: store reading included when the caller passes its start time)."""
    from fem.rock_pass import build_rocks, rock_pass, rock_size

    t_start = time.time() if t_start is None else t_start
    th, mat = scene["thermal"], scene["material"]
    velocity = _check_pass(scene, boundary, velocity)
    cp = specific_heat(mat)
    t0 = mat["initial_temperature_K"]
    report = [s * UM for s in th["report_slips_um"] if s * UM <= ns.slip[-1] + 1e-12]
    size = rock_size(scene, length=dims["length"], d50=dims["d50"], slip=float(ns.slip[-1]))
    ops = rock = None
    if boundary != "fixed":
        t1 = time.time()
        ops, rock = build_rocks(scene, size, dims["slab"], [boundary])
        ops = ops[boundary]
        print(f"[thermal_rock] {boundary} rock: depth {size['depth'] / UM:.1f} um, h {size['h_i'] / UM:.3g} -> "
              f"{size['h_far'] / UM:.3g} um, {ops.K.shape[0] + ops.n_far} dofs ({time.time() - t1:.1f} s)",
              file=sys.stderr, flush=True)
    t1 = time.time()
    if boundary == "fixed":
        res = thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=velocity, substeps=th["substeps_per_sample"],
                                  t0=t0, t_wall=t0, report_slips=report)
        res["heat_created_J"] = res["heat_created_J"] + (ns.heat_walls[-1] - ns.heat_walls[0])
        res["rock_heat_fraction"] = float("nan")
        res["far_out_J"] = float("nan")
    else:
        res = rock_pass(ns, ops, ops, k_c=k_c, cp=cp, velocity=velocity, substeps=th["substeps_per_sample"],
                        t0=t0, report_slips=report)
    integration = time.time() - t1
    from coupling.network import mpi_rank
    if mpi_rank() != 0:                        # under mpirun: the solves were shared, rank 0 writes
        return res
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with stage.atomic_file(out) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(boundary=boundary, velocity_m_per_s=float(velocity), k_c_W_per_K=float(k_c), c_p=cp,
                       t0_K=t0, substeps_per_sample=int(th["substeps_per_sample"]),
                       energy_rel_error=float(res["energy_rel_error"]), heat_created_J=float(res["heat_created_J"]),
                       rock_heat_fraction=float(res["rock_heat_fraction"]), far_out_J=float(res["far_out_J"]),
                       rock_depth_m=size["depth"], rock_h_interface_m=size["h_i"], rock_h_far_m=size["h_far"],
                       integration_s=integration)
        f.create_dataset("slip_m", data=ns.slip)
        f.create_dataset("T_final_K", data=res["T"])
        if ops is not None:
            f.create_dataset("T_rock_lower_K", data=res["T_rocks"][0])
            f.create_dataset("T_rock_upper_K", data=res["T_rocks"][1])
            f.create_dataset("rock_coords_m", data=ops.coords)
            if rock is not None:
                f.attrs["fem_cells"] = int(rock.mesh.topology.index_map(2).size_local)
        for s, val in res["reports"].items():
            g = f.create_group(f"reports/slip_{s / UM:g}um")
            if isinstance(val, tuple):
                g.create_dataset("T_K", data=val[0])
                g.create_dataset("T_rock_lower_K", data=val[1][0])
                g.create_dataset("T_rock_upper_K", data=val[1][1])
            else:
                g.create_dataset("T_K", data=val)
        f.attrs["started_at_s"] = t_start                      # epoch seconds: the passes' span under make -j
        f.attrs["wall_clock_s"] = time.time() - t_start        # last: everything of the pass
    print(f"[thermal_rock] V = {velocity:g} m/s, {boundary}: T_max = {res['T'].max():.1f} K"
          + (f", rock share {res['rock_heat_fraction']:.3f}" if boundary != "fixed" else "")
          + f", energy {res['energy_rel_error']:+.1e} ({integration:.1f} s) -> {out}", file=sys.stderr, flush=True)
    return res


def run_pass(args):
    t_start = time.time()
    scene = stage.load(args)
    _check_pass(scene, args.boundary, args.velocity)
    k_c = _k_c(scene, args.kc)
    ns, dims = _load_samples(args.store)
    cache = None
    if args.orders is not None:                # the fill-reducing orders of passes done before
        from coupling.network import OrderCache, use_order_cache
        cache = OrderCache.load(args.orders)
        use_order_cache(cache)
    one_pass(scene, ns, dims, k_c=k_c, boundary=args.boundary, velocity=args.velocity, out=args.out,
             t_start=t_start)
    from coupling.network import mpi_rank
    if cache is not None and mpi_rank() == 0:
        print(f"[thermal_rock] orders: {cache.hits} reused, {cache.misses} made ({args.orders})", file=sys.stderr,
              flush=True)
        if cache.misses:
            Path(args.orders).parent.mkdir(parents=True, exist_ok=True)
            cache.save(args.orders)


# -- verification of the rock operators ---------------------------------------------------------
def verify_rock(scene: dict, out: Path) -> dict:
    """fem.verify on the operators the passes use (the scene's k and alpha, its divisions)."""
    from fem import verify

    rk, mat = scene["rock"], scene["material"]
    hd, ts = [int(v) for v in rk["verify_h_divisions"]], [int(v) for v in rk["verify_dt_steps"]]
    ver = verify.verification(hd, ts, h_steps=1000, dt_division=2 * hd[-1],
                              conductivity=mat["conductivity_W_per_mK"], diffusivity=mat["diffusivity_m2_per_s"])
    for case, r in ver["cases"].items():
        print(f"[thermal_rock] rock operators against {case}: L2 rates in h {[round(x, 3) for x in r['rate_h']]}, "
              f"in dt {[round(x, 3) for x in r['rate_dt']]}", file=sys.stderr, flush=True)
    if not ver["passed"]:
        print("[thermal_rock] WARNING, rock verification below its thresholds: " + "; ".join(ver["failures"]),
              file=sys.stderr, flush=True)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, ver)
    return ver


def run_verify(args):
    verify_rock(stage.load(args), args.out)


# -- gather -----------------------------------------------------------------------------------
def _read_pass(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        res = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        res["T"] = f["T_final_K"][()]
        res["slip_m"] = f["slip_m"][()]
        if "T_rock_lower_K" in f:
            res["T_rocks"] = [f["T_rock_lower_K"][()], f["T_rock_upper_K"][()]]
            res["rock_coords_m"] = f["rock_coords_m"][()]
    return res


def gather(scene: dict, *, store, verify_path, pass_paths, out: Path, kc_path=None) -> dict:
    from fem.rock_pass import build_rocks, rock_size

    net, th, rk = scene["network"], scene["thermal"], scene["rock"]
    out = Path(out)
    base = out.parent
    expected = {(b, V): base / name for b, V, name in pass_files(scene)}
    pass_paths = [Path(p) for p in pass_paths] if pass_paths else list(expected.values())
    results, main = {b: {} for b in boundaries(scene)}, rk["boundary"]
    velocities = [float(V) for V in th["velocities_m_per_s"]]
    seen = set()
    for p in pass_paths:
        if not p.exists():
            raise StageError(f"pass file {p} is missing")
        res = _read_pass(p)
        key = (res["boundary"], float(res["velocity_m_per_s"]))
        if key not in expected:
            raise StageError(f"{p}: pass {key} is not one of this scene's passes {sorted(expected)}")
        if key in seen:
            raise StageError(f"{p}: pass {key} given twice")
        seen.add(key)
        results[key[0]][key[1]] = res
    missing = sorted(set(expected) - seen)
    if missing:
        raise StageError(f"passes missing: {missing} (expected files {[str(expected[m]) for m in missing]})")
    every = [r for per_v in results.values() for r in per_v.values()]
    first = every[0]
    for r in every:
        if not (np.array_equal(r["slip_m"], first["slip_m"]) and r["k_c_W_per_K"] == first["k_c_W_per_K"]
                and r["substeps_per_sample"] == first["substeps_per_sample"]):
            raise StageError("the pass files disagree on the samples, k_c or substeps: rerun the passes")
    k_c, cp, t0, slip = float(first["k_c_W_per_K"]), float(first["c_p"]), float(first["t0_K"]), first["slip_m"]
    if kc_path is not None and k_c != _k_c(scene, kc_path):
        raise StageError(f"the passes ran with k_c = {k_c:g} W/K, the scene / {kc_path} give {_k_c(scene, kc_path):g}: "
                         "rerun the passes")
    ver = read_json(verify_path)
    geo = _geometry(store, scene)
    if geo["samples"] != slip.size:
        raise StageError(f"the store has {geo['samples']} samples, the passes {slip.size}: rerun the passes")
    edges = geo["edges"]
    for r in every:
        r["T_std"] = float(thermal.slice_corrected(r["T"], geo["y_last"], edges).std())
    size = rock_size(scene, length=geo["length"], d50=geo["d50"], slip=float(slip[-1]))
    depth, h_i, h_far = size["depth"], size["h_i"], size["h_far"]
    kinds = [b for b in results if b != "fixed"]
    ops, rock = build_rocks(scene, size, geo["slab"], kinds)
    for b in kinds:                                    # the rebuilt rock must be the passes' rock
        for V, r in results[b].items():
            if r["rock_coords_m"].shape != ops[b].coords.shape or not np.allclose(r["rock_coords_m"], ops[b].coords,
                                                                                  rtol=0, atol=1e-12 * depth):
                raise StageError(f"the {b} rock rebuilt by gather differs from the one of the V = {V:g} pass")
    n_cells = n_dofs = None
    if rock is not None:
        n_cells = rock.mesh.topology.index_map(2).size_local
        n_dofs = ops["fem"].K.shape[0] + ops["fem"].n_far
    figs = base / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    xdmf = []
    if rock is not None and rk["xdmf"]:
        for side, idx in (("lower", 0), ("upper", 1)):
            p = base / f"rock_{side}.xdmf"
            _write_xdmf(p, rock, ops["fem"], {f"T_V{V:g}": results["fem"][V]["T_rocks"][idx] for V in velocities})
            xdmf.append(p.name)
    figures = _figures(figs, results, ops, rock, main, velocities, geo["y_last"], float(slip[-1]), edges, geo["y_bot"], geo["y_top"],
                       geo["y_wall_bot"], geo["y_wall_top"], geo["x_last"], geo["r_g"], depth, t0)
    write_json(figs / "index_thermal_rock.json", {"figures": figures, "xdmf": xdmf})
    # the stage's target last: make sees it only when everything else is there
    with stage.atomic_file(out) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(k_c_W_per_K=k_c, c_p=cp, source_scene=net["source_scene"], rock_depth_m=depth,
                       boundary=main, slab_thickness_m=geo["slab"])
        f.create_dataset("edges_m", data=edges)
        f.create_dataset("slip_m", data=slip)
        for b, per_v in results.items():
            for V, res in per_v.items():
                g = f.create_group(f"{b}/V_{V:g}")
                g.create_dataset("T_final_K", data=res["T"])
                if "T_rocks" in res:
                    g.create_dataset("T_rock_lower_K", data=res["T_rocks"][0])
                    g.create_dataset("T_rock_upper_K", data=res["T_rocks"][1])
                    g.attrs.update(rock_heat_fraction=res["rock_heat_fraction"], far_out_J=res["far_out_J"])
                g.attrs.update(energy_rel_error=res["energy_rel_error"], heat_created_J=res["heat_created_J"],
                               wall_clock_s=res["wall_clock_s"])
        if "fem" in ops:
            f.create_dataset("fem/coords_m", data=ops["fem"].coords)
        if "chain" in ops:
            f.create_dataset("chain/depth_m", data=ops["chain"].coords[:, 1])

    def per_v(b, key, nd=2):
        return [round(float(results[b][V][key]), nd) for V in velocities]

    rock_runs = [res for b in kinds for res in results[b].values()]
    erf, ierf = ver["cases"].get("dirichlet"), ver["cases"].get("flux")
    summary = {"source_scene": net["source_scene"], "k_c_W_per_K": k_c, "rock_boundary": main,
               "rock_depth_um": round(depth / UM, 2), "rock_h_interface_um": round(h_i / UM, 4),
               "rock_h_far_um": round(h_far / UM, 3),
               "V_m_per_s": list(th["velocities_m_per_s"]),
               "T_max_K": [round(float(results[main][V]["T"].max()), 2) for V in velocities],
               "T_p999_K": [round(float(np.percentile(results[main][V]["T"], 99.9)), 2) for V in velocities],
               "T_std_K": per_v(main, "T_std"),
               "rock_heat_fraction": per_v(main, "rock_heat_fraction", 4) if main != "fixed" else None,
               "coupled_energy_rel_error": float(f"{max(abs(r_['energy_rel_error']) for r_ in rock_runs):.3g}")
               if rock_runs else None,
               # the verification of the operators the rock passes use (fem.verify)
               "erf_L2_rate_h": round(erf["rate_h"][-1], 3), "erf_L2_rate_dt": round(erf["rate_dt"][-1], 3),
               "erf_verification": {k: (v if isinstance(v, str) else [float(f"{x:.4g}") for x in v])
                                    for k, v in erf.items()},
               "rock_verification_operators": ver["operators"], "rock_verification_passed": bool(ver["passed"]),
               "slip_um": round(float(slip[-1]) / UM, 3), "thermal_samples": int(slip.size),
               "thermal_substeps_per_sample": th["substeps_per_sample"]}
    if ierf is not None:
        summary.update(ierfc_L2_rate_h=round(ierf["rate_h"][-1], 3), ierfc_L2_rate_dt=round(ierf["rate_dt"][-1], 3))
    if rock is not None:
        summary.update(fem_cells=int(n_cells), fem_dofs=int(n_dofs), fem_cells_total=2 * int(n_cells),
                       fem_dofs_total=2 * int(n_dofs))
    if "chain" in ops:
        summary["chain_nodes"] = int(ops["chain"].K.shape[0] + 1)
    for b in results:
        if b == main:
            continue
        summary[f"T_max_K_{b}"] = [round(float(results[b][V]["T"].max()), 2) for V in velocities]
        summary[f"T_std_K_{b}"] = per_v(b, "T_std")
        summary[f"T_max_minus_{b}_K"] = [round(float(results[main][V]["T"].max() - results[b][V]["T"].max()), 2)
                                         for V in velocities]
        if b != "fixed":
            summary[f"rock_heat_fraction_{b}"] = per_v(b, "rock_heat_fraction", 4)
    # each pass's own wall-clock (its process: store read, rock built, integration, file),
    # their sum, and the integration alone
    summary["pass_wall_clock_s"] = {b: per_v(b, "wall_clock_s") for b in results}
    summary["pass_wall_clock_sum_s"] = round(sum(float(r["wall_clock_s"]) for r in every), 2)
    summary["pass_integration_s"] = {b: per_v(b, "integration_s") for b in results}
    summary["verify_wall_clock_s"] = ver.get("wall_clock_s")
    # the stage's time is its passes' and verification's as well as the gather's (summary.json)
    summary["wall_clock_parts_s"] = {"passes_sum": summary["pass_wall_clock_sum_s"],
                                     "verify": summary["verify_wall_clock_s"]}
    # what a user waits for: from the first pass's start to the end of this gather (make -j N
    # runs the passes side by side; a stage resumed in a later session has no meaningful span)
    starts = [float(r["started_at_s"]) for r in every if "started_at_s" in r]
    if len(starts) == len(every) and starts:
        summary["stage_elapsed_s"] = round(time.time() - min(starts), 1)
    return summary


def run_gather(args):
    scene = stage.load(args)
    verify_path = args.verify or Path(args.out).parent / VERIFY_FILE
    return gather(scene, store=args.store, verify_path=verify_path, pass_paths=args.passes, out=args.out,
                  kc_path=args.kc)


def run(args):
    """Everything in one process: every pass (the samples read once), the verification, gather."""
    scene = stage.load(args)
    out = Path(args.out)
    k_c = _k_c(scene, args.kc)
    t_start = time.time()
    ns, dims = _load_samples(args.store)
    load_s = time.time() - t_start
    from coupling.network import OrderCache, use_order_cache
    use_order_cache(OrderCache())              # the later passes reuse the orders of the first ones
    paths = []
    for b, V, name in pass_files(scene):
        one_pass(scene, ns, dims, k_c=k_c, boundary=b, velocity=V, out=out.parent / name,
                 t_start=time.time() - load_s)         # each pass is charged the store read, as alone
        paths.append(out.parent / name)
    verify_rock(scene, out.parent / VERIFY_FILE)
    return gather(scene, store=args.store, verify_path=out.parent / VERIFY_FILE, pass_paths=paths, out=out,
                  kc_path=args.kc)


def _rock_grid(rock, ops, T_free, *, flip: bool, y0: float):
    """pyvista grid of a FEM rock placed in the gouge frame: y0 - y (lower) or y0 + y (upper)."""
    import dolfinx.plot
    import pyvista as pv
    import dolfinx
    V = dolfinx.fem.FunctionSpace(rock.mesh, ("CG", 1))
    topo, types, geom = dolfinx.plot.create_vtk_mesh(V)
    grid = pv.UnstructuredGrid(topo, types, geom.copy())
    f2f = ops.full_to_free
    vals = np.where(f2f >= 0, T_free[np.maximum(f2f, 0)], ops.t_far)
    pts = grid.points
    pts[:, 1] = y0 - pts[:, 1] if flip else y0 + pts[:, 1]
    grid.points = pts
    grid.point_data["T (K)"] = vals
    return grid


def _write_xdmf(path: Path, rock, ops, fields: dict):
    """The rock mesh and one P1 function per velocity (name T_V<v>) for ParaView."""
    import dolfinx
    from dolfinx.io import XDMFFile
    V = dolfinx.fem.FunctionSpace(rock.mesh, ("CG", 1))
    f2f = ops.full_to_free
    tmp = path.with_name(path.stem + ".tmp.xdmf")
    with XDMFFile(rock.mesh.comm, str(tmp), "w") as xf:
        xf.write_mesh(rock.mesh)
        for name, T_free in fields.items():
            u = dolfinx.fem.Function(V, name=name)
            u.x.array[:] = np.where(f2f >= 0, T_free[np.maximum(f2f, 0)], ops.t_far)
            xf.write_function(u, 0.0)
    tmp.rename(path)
    h5 = tmp.with_suffix(".h5")
    if h5.exists():                           # the heavy data beside it, referenced by name
        text = path.read_text().replace(h5.name, path.with_suffix(".h5").name)
        h5.rename(path.with_suffix(".h5"))
        path.write_text(text)



def _figures(figs, results, ops, rock, main, velocities, y_last, slip_last, edges, y_bot, y_top, y_wall_bot, y_wall_top,
             x_last, r_g, depth, t0) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from coupling import render
    from fem.rock_pass import depth_profile

    names = []
    centres = 0.5 * (edges[1:] + edges[:-1])
    # profile across rock - gouge - rock at the final slip, each velocity (main boundary)
    fig, ax = plt.subplots(figsize=(6.5, 6))
    show = min(depth, 20 * (y_top - y_bot))
    for V in velocities:
        res = results[main][V]
        m, _ = thermal.slice_stats(res["T"], y_last, edges)
        line, = ax.plot(m, centres / UM, label=f"V = {V:g} m/s")
        if "T_rocks" in res:
            for idx, sign, y0 in ((0, -1, y_wall_bot), (1, 1, y_wall_top)):
                zd, Td = depth_profile(ops[main], res["T_rocks"][idx], depth=show)
                ax.plot(Td, (y0 + sign * zd) / UM, color=line.get_color())
    ax.axhspan(y_bot / UM, y_top / UM, color="0.9", zorder=0, label="gouge")
    ax.set_xlabel("temperature (K): slice / lateral mean, final slip")
    ax.set_ylabel("height (um); rock below and above")
    ax.set_title(f"gouge + rock ({main})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    with stage.atomic_file(figs / "rock_profiles.png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    names.append("rock_profiles.png")
    # the boundaries compared: T_max and std versus V
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    for b, per_v in results.items():
        axs[0].semilogx(velocities, [per_v[V]["T"].max() for V in velocities], "o-", label=b)
        axs[1].semilogx(velocities, [per_v[V]["T_std"] for V in velocities], "s-", label=b)
    axs[0].set_ylabel("T_max (K)")
    axs[1].set_ylabel("slice-corrected std (K)")
    for a in axs:
        a.set_xlabel("sliding velocity (m/s)")
        a.legend()
    fig.tight_layout()
    with stage.atomic_file(figs / "rock_boundaries.png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    names.append("rock_boundaries.png")
    # pyvista: rock fields + grains at the final slip, one picture per velocity (FEM rock)
    if rock is not None and "fem" in results:
        crop = 1.0 * (y_top - y_bot)
        for V in velocities:
            res = results["fem"][V]
            grids = []
            for idx, flip, y0 in ((0, True, y_wall_bot), (1, False, y_wall_top)):
                g = _rock_grid(rock, ops["fem"], res["T_rocks"][idx], flip=flip, y0=y0)
                lo, hi = (y0 - crop, y0) if flip else (y0, y0 + crop)
                grids.append(g.clip_box([-1.0, 1.0, lo, hi, -1.0, 1.0], invert=False))
            clim = [t0, float(max(res["T"].max(), t0 + 1.0))]
            name = f"rock_field_V{V:g}.png"
            with stage.atomic_file(figs / name) as tmp:
                render.rock_and_grains(tmp, grids, (x_last, y_last, r_g, res["T"]), clim=clim,
                                       title=f"V = {V:g} m/s, slip {slip_last / UM:.0f} um: grains and rock "
                                             f"(upper rock in its own frame)")
            names.append(name)
    return names


def add_args(p):
    p.add_argument("--store", required=True, help="store.h5 of the source scene")
    p.add_argument("--kc", help="kc_calibration.json (k_c, unless the scene sets it)")
    p.add_argument("--out", required=True, help="thermal_rock.h5")


def pass_args(p):
    p.add_argument("--store", required=True, help="store.h5 of the source scene")
    p.add_argument("--kc", help="kc_calibration.json (k_c, unless the scene sets it)")
    p.add_argument("--boundary", required=True, choices=("fem", "chain", "fixed"))
    p.add_argument("--velocity", required=True, type=float, help="m/s, one of thermal.velocities_m_per_s")
    p.add_argument("--out", required=True, type=Path, help="rock/<boundary>_V<velocity>.h5")
    p.add_argument("--orders", type=Path, help="a file of fill-reducing orders (network.OrderCache) to reuse "
                   "and add to: the passes of one boundary at other velocities have the same patterns")


def verify_args(p):
    p.add_argument("--out", required=True, type=Path, help="rock/verify.json")


def gather_args(p):
    p.add_argument("--store", required=True, help="store.h5 of the source scene")
    p.add_argument("--kc", help="kc_calibration.json: if given, the passes' k_c must be the one it (or the scene) gives")
    p.add_argument("--verify", type=Path, help="verify.json (default: rock/verify.json beside --out)")
    p.add_argument("--passes", nargs="+", type=Path,
                   help="every pass file of the scene (default: those of pass_files beside --out)")
    p.add_argument("--out", required=True, type=Path, help="thermal_rock.h5")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "pass":
        return stage.main("thermal_rock pass", run_pass, argv[1:], add_args=pass_args, metrics_file=False)
    if argv and argv[0] == "verify":
        return stage.main("thermal_rock verify", run_verify, argv[1:], add_args=verify_args, metrics_file=False)
    if argv and argv[0] == "gather":
        return stage.main("thermal_rock", run_gather, argv[1:], description=__doc__, add_args=gather_args)
    return stage.main("thermal_rock", run, argv, description=__doc__, add_args=add_args)


if __name__ == "__main__":
    sys.exit(main())
