"""Stage `thermal_rock` (SPEC 5): the second thermal pass of the source scene's DEM run with
the wall rock: grains touching a wall exchange heat with the rock surface at their contact
points, the upper rock moving with the upper wall.  The rock is the 2D gmsh + dolfinx mesh
(rock.boundary = "fem") or the reference study's 1D chain ("chain"); the same samples are
run with the other boundaries of rock.compare (walls held at 300 K: "fixed") for comparison.
It also reports the verification of the rock solver against the erf half-space solution.
scene.json + <source>/store.h5 + kc_calibration.json -> thermal_rock.h5 + thermal_rock.json
+ figures/ + rock_V*.xdmf."""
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
from coupling.scene import read_json, write_json
from coupling.store import Store

UM = 1e-6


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


def run(args):
    from fem import verify
    from fem.rock_pass import build_rocks, rock_pass, rock_size

    scene = stage.load(args)
    net, th, mat, rk = scene["network"], scene["thermal"], scene["material"], scene["rock"]
    k_c = net["k_c_W_per_K"] or read_json(args.kc)["k_c_W_per_K"]
    cp = mat["conductivity_W_per_mK"] / (mat["density_kg_m3"] * mat["diffusivity_m2_per_s"])
    t0 = mat["initial_temperature_K"]
    out = Path(args.out)
    figs = out.parent / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    t_load = time.time()
    with Store(args.store) as st:
        ns = thermal.load_samples(st, points=True)
        slab, d50, length = st.attrs["slab_thickness_m"], st.attrs["d50_m"], st.attrs["length_m"]
        y_all = st.field("y")
        r = st.radius
        y_bot = float(y_all[:, st.type == WALL_BOTTOM].mean() + r[st.type == WALL_BOTTOM].mean())
        y_top = float(y_all[-1, st.type == WALL_TOP].mean() - r[st.type == WALL_TOP].mean())
        y_wall_bot = float(y_all[:, st.type == WALL_BOTTOM].mean())
        y_wall_top = float(y_all[-1, st.type == WALL_TOP].mean())
        x_last = st.sample(st.steps.size - 1, "x")["x"][st.grains]
        r_g = r[st.grains]
        dy = scene["analysis"]["slice_thickness_d50"] * d50
        edges = y_bot + dy * np.arange(int(np.ceil((y_top - y_bot) / dy)) + 1)
    print(f"[thermal_rock] {len(ns.slip)} samples of {args.store} read in {time.time() - t_load:.1f} s",
          file=sys.stderr, flush=True)
    velocities = th["velocities_m_per_s"]
    size = rock_size(scene, length=length, d50=d50, slip=float(ns.slip[-1]))
    depth, h_i, h_far = size["depth"], size["h_i"], size["h_far"]
    boundaries = [rk["boundary"]] + [b for b in rk["compare"] if b != rk["boundary"]]
    t1 = time.time()
    ops, rock = build_rocks(scene, size, slab, boundaries)
    if rock is not None:
        n_cells = rock.mesh.topology.index_map(2).size_local
        n_dofs = ops["fem"].K.shape[0] + ops["fem"].n_far
    print(f"[thermal_rock] rock depth {depth / UM:.1f} um, h {h_i / UM:.3g} -> {h_far / UM:.3g} um"
          + (f"; FEM: {n_cells} cells, {n_dofs} dofs per rock" if rock else "")
          + (f"; chain: {ops['chain'].K.shape[0] + 1} nodes" if "chain" in ops else "")
          + f" ({time.time() - t1:.1f} s)", file=sys.stderr, flush=True)
    report = [s * UM for s in th["report_slips_um"] if s * UM <= ns.slip[-1] + 1e-12]
    results = {b: {} for b in boundaries}
    t_start, done, total = time.time(), 0, len(velocities) * len(boundaries)
    for V in velocities:
        for b in boundaries:
            t1 = time.time()
            if b == "fixed":
                res = thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=th["substeps_per_sample"],
                                          t0=t0, t_wall=t0, report_slips=report)
                created = res["heat_created_J"] + (ns.heat_walls[-1] - ns.heat_walls[0])
                res["rock_heat_fraction"] = float("nan")
                res["heat_created_J"] = created
            else:
                res = rock_pass(ns, ops[b], ops[b], k_c=k_c, cp=cp, velocity=V, substeps=th["substeps_per_sample"],
                                t0=t0, report_slips=report)
            res["T_std"] = float(thermal.slice_corrected(res["T"], ns.y[-1], edges).std())
            res["wall_clock_s"] = time.time() - t1
            results[b][V] = res
            done += 1
            left = (time.time() - t_start) / done * (total - done)
            print(f"[thermal_rock] V = {V:g} m/s, {b}: T_max = {res['T'].max():.1f} K, std = {res['T_std']:.1f} K"
                  + (f", rock share {res['rock_heat_fraction']:.3f}" if b != "fixed" else "")
                  + f", energy {res['energy_rel_error']:+.1e} ({res['wall_clock_s']:.1f} s; {done}/{total}, "
                  f"{left:.0f} s left)", file=sys.stderr, flush=True)
    main = rk["boundary"]
    # -- verification of the rock solver (erf half-space), SPEC 5 / issue item 5 --------------
    t1 = time.time()
    hd, ts = [int(v) for v in rk["verify_h_divisions"]], [int(v) for v in rk["verify_dt_steps"]]
    ver = verify.study("dirichlet", h_divisions=hd, h_steps=1000, dt_steps=ts, dt_division=2 * hd[-1])
    print(f"[thermal_rock] erf half-space: L2 rates in h {ver['rate_h']}, in dt {ver['rate_dt']} "
          f"({time.time() - t1:.1f} s)", file=sys.stderr, flush=True)
    # -- outputs ----------------------------------------------------------------------------
    with stage.atomic_file(out) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(k_c_W_per_K=k_c, c_p=cp, source_scene=net["source_scene"], rock_depth_m=depth,
                       boundary=main, slab_thickness_m=slab)
        f.create_dataset("edges_m", data=edges)
        f.create_dataset("slip_m", data=ns.slip)
        for b, per_v in results.items():
            for V, res in per_v.items():
                g = f.create_group(f"{b}/V_{V:g}")
                g.create_dataset("T_final_K", data=res["T"])
                if "T_rocks" in res:
                    g.create_dataset("T_rock_lower_K", data=res["T_rocks"][0])
                    g.create_dataset("T_rock_upper_K", data=res["T_rocks"][1])
                    g.attrs.update(rock_heat_fraction=res["rock_heat_fraction"], far_out_J=res["far_out_J"])
                g.attrs.update(energy_rel_error=res["energy_rel_error"], heat_created_J=res["heat_created_J"])
        if "fem" in ops:
            f.create_dataset("fem/coords_m", data=ops["fem"].coords)
        if "chain" in ops:
            f.create_dataset("chain/depth_m", data=ops["chain"].coords[:, 1])
    xdmf = []
    if rock is not None and rk["xdmf"]:
        for side, idx in (("lower", 0), ("upper", 1)):
            p = out.parent / f"rock_{side}.xdmf"
            _write_xdmf(p, rock, ops["fem"], {f"T_V{V:g}": results["fem"][V]["T_rocks"][idx] for V in velocities})
            xdmf.append(p.name)
    figures = _figures(figs, results, ops, rock, main, velocities, ns, edges, y_bot, y_top, y_wall_bot,
                       y_wall_top, x_last, r_g, depth, t0)
    write_json(figs / "index_thermal_rock.json", {"figures": figures, "xdmf": xdmf})

    def per_v(b, key):
        return [round(float(results[b][V][key]), 2) if key != "rock_heat_fraction"
                else round(float(results[b][V][key]), 4) for V in velocities]

    rock_runs = [res for b in boundaries if b != "fixed" for res in results[b].values()]
    summary = {"source_scene": net["source_scene"], "k_c_W_per_K": k_c, "rock_boundary": main,
               "rock_depth_um": round(depth / UM, 2), "rock_h_interface_um": round(h_i / UM, 4),
               "rock_h_far_um": round(h_far / UM, 3),
               "V_m_per_s": list(velocities),
               "T_max_K": [round(float(results[main][V]["T"].max()), 2) for V in velocities],
               "T_std_K": per_v(main, "T_std"),
               "rock_heat_fraction": per_v(main, "rock_heat_fraction") if main != "fixed" else None,
               "coupled_energy_rel_error": float(f"{max(abs(r_['energy_rel_error']) for r_ in rock_runs):.3g}")
               if rock_runs else None,
               "erf_L2_rate_h": round(ver["rate_h"][-1], 3), "erf_L2_rate_dt": round(ver["rate_dt"][-1], 3),
               "erf_verification": {k: (v if isinstance(v, str) else [float(f"{x:.4g}") for x in v]) for k, v in ver.items()},
               "slip_um": round(float(ns.slip[-1]) / UM, 3), "thermal_samples": int(ns.slip.size),
               "thermal_substeps_per_sample": th["substeps_per_sample"]}
    if rock is not None:
        summary.update(fem_cells=int(n_cells), fem_dofs=int(n_dofs), fem_cells_total=2 * int(n_cells),
                       fem_dofs_total=2 * int(n_dofs))
    if "chain" in ops:
        summary["chain_nodes"] = int(ops["chain"].K.shape[0] + 1)
    for b in boundaries:
        if b == main:
            continue
        summary[f"T_max_K_{b}"] = [round(float(results[b][V]["T"].max()), 2) for V in velocities]
        summary[f"T_std_K_{b}"] = per_v(b, "T_std")
        summary[f"T_max_minus_{b}_K"] = [round(float(results[main][V]["T"].max() - results[b][V]["T"].max()), 2)
                                         for V in velocities]
        if b != "fixed":
            summary[f"rock_heat_fraction_{b}"] = per_v(b, "rock_heat_fraction")
    summary["pass_wall_clock_s"] = {b: [round(results[b][V]["wall_clock_s"], 2) for V in velocities] for b in boundaries}
    write_json(out.with_suffix(".json"), summary)
    return summary


def _figures(figs, results, ops, rock, main, velocities, ns, edges, y_bot, y_top, y_wall_bot, y_wall_top,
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
        m, _ = thermal.slice_stats(res["T"], ns.y[-1], edges)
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
    fig.savefig(figs / "rock_profiles.png", dpi=110)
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
    fig.savefig(figs / "rock_boundaries.png", dpi=110)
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
            render.rock_and_grains(figs / name, grids, (x_last, ns.y[-1], r_g, res["T"]), clim=clim,
                                   title=f"V = {V:g} m/s, slip {ns.slip[-1] / UM:.0f} um: grains and rock "
                                         f"(upper rock in its own frame)")
            names.append(name)
    return names


def add_args(p):
    p.add_argument("--store", required=True, help="store.h5 of the source scene")
    p.add_argument("--kc", required=True, help="kc_calibration.json (k_c, unless the scene sets it)")
    p.add_argument("--out", required=True, help="thermal_rock.h5")


if __name__ == "__main__":
    sys.exit(stage.main("thermal_rock", run, description=__doc__, add_args=add_args))
