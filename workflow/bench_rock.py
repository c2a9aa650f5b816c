"""Benchmark `make bench-rock`: one coupled step of the thermal_rock pass (grain network of a
dry_H45 sample + the two rocks: fem.coupled.CoupledStep, the rock blocks factorised once per
dt and a Schur complement on their interface dofs, grains + interface solved each step) against
the bare solve of the same rock: the lumped operators of that very pass
(fem.coupled.rock_operators, or the 1D chain) stepped alone by fem.coupled.RockStep, their
matrix M/dt + K factorised once, so that only the right-hand side and the triangular solves
count per step (the discretisation fem/verify.py checks).  Serial, like the pass.  The former
step (fem.coupled.MonolithicStep: grains + rocks assembled and LU-factorised every step) is
timed in the same run as the "before" (``--no-baseline-old`` skips it), and the two answers
compared.  Prints seconds per step and ratios; writes results/bench_rock/bench_rock.json and
summary.json (``ratio_coupled_fem``: the coupled step with two FEM rocks over one bare dolfinx
step of the same rock mesh, ``bare_dolfinx``, the issue's baseline; ``ratio_coupled_fem_over_
lumped``: over one step of the lumped operators, the stricter floor; ``--profile`` prints
where the coupled step's time goes)."""
from __future__ import annotations

import argparse
import os
import json
import sys
import time
from pathlib import Path

import numpy as np
import pyvista  # noqa: F401  (VTK before dolfinx, see workflow/stages/thermal_rock.py)

UM = 1e-6


def bare(ops, steps: int, dt: float = 1e-6) -> dict:
    """Time per step of the rock alone: RockStep on the pass's operators (the matrix
    factorised once, in the constructor), a surface load computed once: per step only the
    right-hand side and the triangular solves."""
    from fem.coupled import RockStep, uniform_surface_power
    s = RockStep(ops, dt)
    load = s.load(uniform_surface_power(ops, 1e6) if ops.kind == "fem" else (np.zeros(1), np.array([1e-6])))
    T = np.full(ops.K.shape[0], ops.t_far)
    T = s.step(T, load=load)
    t0 = time.perf_counter()
    for _ in range(steps):
        T = s.step(T, load=load)
    return {"s_per_step": (time.perf_counter() - t0) / steps, "unknowns": int(ops.K.shape[0])}


def bare_dolfinx(rock, *, conductivity: float, rho_cp: float, t_far: float, flux: float, steps: int,
                 dt: float = 1e-6) -> dict:
    """Time per step of the same rock mesh stepped the way a dolfinx user writes a heat
    equation (the issue's "bare dolfinx rock solve"): backward Euler with the consistent mass,
    the far boundary held at t_far, a uniform flux on the interface; the matrix assembled and
    LU-factorised once (KSP preonly), and per step the right-hand side form assembled,
    lifted and solved.  (Not periodic: dolfinx alone has no periodic constraint; the time
    of a step does not depend on it.)"""
    import dolfinx
    import dolfinx.fem.petsc
    import ufl
    from petsc4py import PETSc
    from fem.mesh import FAR, INTERFACE
    mesh = rock.mesh
    V = dolfinx.fem.FunctionSpace(mesh, ("CG", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    T_n = dolfinx.fem.Function(V)
    T_n.x.array[:] = t_far
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=rock.facet_tags)
    c = dolfinx.fem.Constant(mesh, PETSc.ScalarType(rho_cp / dt))
    kk = dolfinx.fem.Constant(mesh, PETSc.ScalarType(conductivity))
    q = dolfinx.fem.Constant(mesh, PETSc.ScalarType(flux))
    a = dolfinx.fem.form(c * u * v * ufl.dx + kk * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
    L = dolfinx.fem.form(c * T_n * v * ufl.dx + q * v * ds(INTERFACE))
    far = dolfinx.fem.locate_dofs_topological(V, mesh.topology.dim - 1, rock.facet_tags.find(FAR))
    bc = dolfinx.fem.dirichletbc(PETSc.ScalarType(t_far), far, V)
    A = dolfinx.fem.petsc.assemble_matrix(a, bcs=[bc])
    A.assemble()
    b = dolfinx.fem.petsc.create_vector(L)
    ksp = PETSc.KSP().create(mesh.comm)
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    T = dolfinx.fem.Function(V)

    def one():
        with b.localForm() as loc:
            loc.set(0.0)
        dolfinx.fem.petsc.assemble_vector(b, L)
        dolfinx.fem.petsc.apply_lifting(b, [a], [[bc]])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(b, [bc])
        ksp.solve(b, T.vector)
        T.x.scatter_forward()
        T_n.x.array[:] = T.x.array

    one()                                              # (factorises)
    t0 = time.perf_counter()
    for _ in range(steps):
        one()
    out = {"s_per_step": (time.perf_counter() - t0) / steps, "unknowns": int(V.dofmap.index_map.size_local),
           "T_max_K": float(T.x.array.max())}
    ksp.destroy()
    A.destroy()
    b.destroy()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--store", required=True, type=Path)
    p.add_argument("--kc", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--baseline-old", dest="baseline_old", action=argparse.BooleanOptionalAction, default=True,
                   help="also time the former monolithic step (MonolithicStep), the 'before'")
    p.add_argument("--profile", action="store_true", help="cProfile of the coupled FEM steps")
    args = p.parse_args(argv)
    from coupling import thermal
    from coupling.material import specific_heat
    from coupling.network import contact_conductance
    from coupling.scene import read_json
    from coupling.store import Store
    from fem.coupled import CoupledStep, MonolithicStep
    from fem.rock_pass import LOWER, SWEEPS, UPPER, build_rocks, rock_size, wall_contacts
    scene = read_json(args.scene)
    with Store(args.store) as st:
        slab = st.attrs["slab_thickness_m"]
        size = rock_size(scene, length=st.attrs["length_m"], d50=st.attrs["d50_m"],
                         slip=float(st.wall()["slip_m"][-1]))
        ns = thermal.load_samples(st, points=True)
    args.out.mkdir(parents=True, exist_ok=True)
    res = {"steps": args.steps, "rock_depth_um": size["depth"] / UM, "h_interface_um": size["h_i"] / UM}
    ops, rock = build_rocks(scene, size, slab, ("fem", "chain"))
    res["fem_cells"] = int(rock.mesh.topology.index_map(2).size_local)
    for name, o in ops.items():
        res[f"bare_{name}"] = bare(o, 10 * args.steps)          # cheap: more steps, a steadier time
        print(f"[bench-rock] bare rock ({name}, lumped operators, factorised once): "
              f"{res[f'bare_{name}']['s_per_step'] * 1e3:.3f} ms per step ({res[f'bare_{name}']['unknowns']} unknowns)",
              file=sys.stderr, flush=True)
    from coupling.material import rho_cp as volumetric_heat_capacity
    mat = scene["material"]
    res["bare_dolfinx"] = bare_dolfinx(rock, conductivity=mat["conductivity_W_per_mK"] * slab,
                                       rho_cp=volumetric_heat_capacity(mat) * slab,
                                       t_far=mat["initial_temperature_K"], flux=1e6 * slab, steps=10 * args.steps)
    print(f"[bench-rock] bare dolfinx rock step (forms, KSP LU factorised once): "
          f"{res['bare_dolfinx']['s_per_step'] * 1e3:.3f} ms per step ({res['bare_dolfinx']['unknowns']} unknowns)",
          file=sys.stderr, flush=True)
    # the coupled step on a sample of the source run
    k_c = contact_conductance(scene["network"], args.kc)
    cp = specific_heat(scene["material"])
    kk = len(ns.slip) // 2
    C = ns.mass * cp
    links = thermal.interpolated_links(ns, kk, 0.5, k_c)
    contacts = [wall_contacts(ns, kk, w, k_c) for w in (LOWER, UPPER)]
    power = np.full(C.size, 1e-6)
    def timed(cls, o, label, profile=False):
        step = cls(C, o, o, **SWEEPS) if cls is CoupledStep else cls(C, o, o)     # as the pass runs it
        T, T_r = np.full(C.size, 300.0), [np.full(o.K.shape[0], 300.0)] * 2
        T, T_r, _ = step.step(T, T_r, 1e-6, links, k_c, contacts, source=power)    # (factorises the rocks)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            T, T_r, _ = step.step(T, T_r, 1e-6, links, k_c, contacts, source=power)
        dt_step = (time.perf_counter() - t0) / args.steps
        if profile:                                   # more steps, profiled apart from the timing
            import cProfile
            import pstats
            prof = cProfile.Profile()
            prof.enable()
            Tp, Tp_r = T, T_r
            for _ in range(args.steps):
                Tp, Tp_r, _ = step.step(Tp, Tp_r, 1e-6, links, k_c, contacts, source=power)
            prof.disable()
            print(f"[bench-rock] profile of {args.steps} more coupled steps ({label}):", file=sys.stderr)
            pstats.Stats(prof, stream=sys.stderr).sort_stats(os.environ.get("SORT", "tottime")).print_stats(
                int(os.environ.get("NPROF", "12")))
        return dt_step, T, T_r

    for name, o in ops.items():
        t_new, T, T_r = timed(CoupledStep, o, name, profile=args.profile)
        res[f"coupled_{name}"] = {"s_per_step": t_new, "unknowns": int(C.size + 2 * o.K.shape[0]), "grains": int(C.size)}
        print(f"[bench-rock] coupled step, grains + 2 rocks ({name}): {t_new * 1e3:.2f} ms "
              f"({res[f'coupled_{name}']['unknowns']} unknowns)", file=sys.stderr, flush=True)
        if args.baseline_old:
            t_old, T_o, T_ro = timed(MonolithicStep, o, name + " monolithic")
            scale = max(float(np.max(T)) - 300.0, 1e-300)
            diff = max(float(np.abs(T - T_o).max()), max(float(np.abs(a - b).max()) for a, b in zip(T_r, T_ro)))
            res[f"coupled_{name}_monolithic_old"] = {"s_per_step": t_old,
                                                     "max_abs_diff_K_after_steps": diff,
                                                     "max_rel_diff_to_rise": diff / scale}
            print(f"[bench-rock] before: monolithic LU step ({name}): {t_old * 1e3:.2f} ms; speed-up "
                  f"{t_old / t_new:.1f}; answers differ by {diff:.2e} K after {args.steps + 1} steps "
                  f"(rise {scale:.3g} K)", file=sys.stderr, flush=True)
    # the pass's own sub-steps: whole sample intervals (both samples' links and wall
    # contacts, interpolated), solved together (CoupledStep.steps) and, as before, one by one
    from fem.rock_pass import common_interval, interval_substeps
    n_int = max(1, args.steps // 4)
    ds_common = common_interval(ns)
    for name, o in ops.items():
        step = CoupledStep(C, o, o, **SWEEPS)
        T, T_r = np.full(C.size, 300.0), [np.full(o.K.shape[0], 300.0)] * 2
        dt, subs = interval_substeps(ns, kk - 1, k_c=k_c, velocity=1.0, substeps=4, ds_common=ds_common)
        T, T_r, _ = step.steps(T, T_r, dt, subs)[-1]                  # (factorises the rocks)
        ivals = [interval_substeps(ns, kk + i, k_c=k_c, velocity=1.0, substeps=4, ds_common=ds_common)
                 for i in range(n_int)]
        out = {}
        for mode in ("together", "one_by_one"):
            Tm, Tm_r = T, T_r
            nsub, t0 = 0, time.perf_counter()
            for dt_i, subs_i in ivals:
                if mode == "together":
                    Tm, Tm_r, _ = step.steps(Tm, Tm_r, dt_i, subs_i)[-1]
                else:
                    for sb in subs_i:
                        Tm, Tm_r, _ = step.step(Tm, Tm_r, dt_i, sb["links"], k_c, sb["contacts"], source=sb["source"],
                                                rock_sources=sb["rock_sources"])
                nsub += len(subs_i)
            out[mode] = {"s_per_substep": (time.perf_counter() - t0) / nsub, "T_max_K": float(Tm.max())}
        out["contacts_per_rock"] = [int(sb.size) for sb, _, _ in subs[0]["contacts"]]
        res[f"pass_{name}"] = out
        print(f"[bench-rock] the pass's sub-steps ({name}, {n_int} sample intervals of 4): "
              f"{out['together']['s_per_substep'] * 1e3:.2f} ms each solved together, "
              f"{out['one_by_one']['s_per_substep'] * 1e3:.2f} ms one by one", file=sys.stderr, flush=True)
    for name in ops:
        # the coupled step against two bare rocks of the same kind (it solves both)
        res[f"ratio_coupled_{name}_over_two_bare_rocks"] = res[f"coupled_{name}"]["s_per_step"] / (2 * res[f"bare_{name}"]["s_per_step"])
    print(f"ratio coupled step (FEM rocks) / 2 bare FEM rock steps = {res['ratio_coupled_fem_over_two_bare_rocks']:.1f}; "
          f"coupled (chains) / 2 bare chain steps = {res['ratio_coupled_chain_over_two_bare_rocks']:.1f}")
    summary = {"ratio_coupled_fem": res["coupled_fem"]["s_per_step"] / res["bare_dolfinx"]["s_per_step"],
               "ratio_coupled_fem_over_lumped": res["coupled_fem"]["s_per_step"] / res["bare_fem"]["s_per_step"],
               "bare_dolfinx_ms": res["bare_dolfinx"]["s_per_step"] * 1e3,
               "coupled_fem_ms": res["coupled_fem"]["s_per_step"] * 1e3,
               "bare_fem_ms": res["bare_fem"]["s_per_step"] * 1e3,
               "ratio_coupled_chain": res["coupled_chain"]["s_per_step"] / res["bare_chain"]["s_per_step"],
               "coupled_chain_ms": res["coupled_chain"]["s_per_step"] * 1e3,
               "pass_fem_substep_ms": res["pass_fem"]["together"]["s_per_substep"] * 1e3,
               "pass_fem_substep_one_by_one_ms": res["pass_fem"]["one_by_one"]["s_per_substep"] * 1e3,
               "ratio_pass_fem": res["pass_fem"]["together"]["s_per_substep"] / res["bare_dolfinx"]["s_per_step"],
               "pass_chain_substep_ms": res["pass_chain"]["together"]["s_per_substep"] * 1e3,
               "grains": int(C.size), "fem_rock_unknowns": res["bare_fem"]["unknowns"], "steps": args.steps}
    if args.baseline_old:
        summary.update({"before_coupled_fem_ms": res["coupled_fem_monolithic_old"]["s_per_step"] * 1e3,
                        "before_ratio_coupled_fem": res["coupled_fem_monolithic_old"]["s_per_step"] / res["bare_dolfinx"]["s_per_step"],
                        "before_coupled_chain_ms": res["coupled_chain_monolithic_old"]["s_per_step"] * 1e3,
                        "speedup_coupled_fem": res["coupled_fem_monolithic_old"]["s_per_step"] / res["coupled_fem"]["s_per_step"],
                        "max_rel_diff_to_monolithic": max(res[f"coupled_{n}_monolithic_old"]["max_rel_diff_to_rise"] for n in ops)})
    print(f"ratio_coupled_fem = {summary['ratio_coupled_fem']:.2f} (coupled step with two FEM rocks / one bare "
          f"dolfinx rock step); against one step of the lumped operators factorised once: "
          f"{summary['ratio_coupled_fem_over_lumped']:.2f}")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True))
    (args.out / "bench_rock.json").write_text(json.dumps(res, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
