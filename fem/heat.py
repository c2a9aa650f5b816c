"""Heat equation in the wall rock with dolfinx 0.5 (SPEC 5): rho c_p dT/dt = div(k grad T).

Backward Euler in time, P1 in space, periodic in x (dolfinx_mpc constraint), far boundary
held at T_far.  The forms are compiled, the matrix assembled and the solver set up once;
each step only assembles the right-hand side (STYLE 6).  The interface (y = 0) takes either
a prescribed temperature (Dirichlet, for verification) or a prescribed heat flux into the
rock (W/m2, a dolfinx Function on the mesh or a constant) - the coupling with the grains
(a later step) uses the flux form.
"""
from __future__ import annotations

import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from .mesh import FAR, INTERFACE, LEFT, RIGHT, RockMesh


class RockHeat:
    def __init__(self, rock: RockMesh, *, conductivity: float, rho_cp: float, dt: float,
                 t_far: float, t_init: float, interface: str = "flux", t_interface: float | None = None,
                 degree: int = 1):
        import dolfinx
        import dolfinx.fem.petsc  # noqa: F401
        import dolfinx_mpc

        if interface not in ("flux", "dirichlet"):
            raise ValueError(f"interface must be 'flux' or 'dirichlet', got {interface!r}")
        self.rock = rock
        mesh = rock.mesh
        self.comm = mesh.comm
        self.V = dolfinx.fem.FunctionSpace(mesh, ("CG", degree))
        fdim = mesh.topology.dim - 1
        ft = rock.facet_tags
        self.k = conductivity
        self.rho_cp = rho_cp
        self.dt_value = dt
        bcs = []
        far_dofs = dolfinx.fem.locate_dofs_topological(self.V, fdim, ft.find(FAR))
        self.t_far = dolfinx.fem.Constant(mesh, PETSc.ScalarType(t_far))
        bcs.append(dolfinx.fem.dirichletbc(self.t_far, far_dofs, self.V))
        self.t_surf = dolfinx.fem.Constant(mesh, PETSc.ScalarType(t_interface if t_interface is not None else t_init))
        if interface == "dirichlet":
            surf_dofs = dolfinx.fem.locate_dofs_topological(self.V, fdim, ft.find(INTERFACE))
            bcs.append(dolfinx.fem.dirichletbc(self.t_surf, surf_dofs, self.V))
        self.bcs = bcs
        L = rock.length

        def right(x):
            return np.isclose(x[0], L)

        def to_left(x):
            y = x.copy()
            y[0] = x[0] - L
            return y

        self.mpc = dolfinx_mpc.MultiPointConstraint(self.V)
        self.mpc.create_periodic_constraint_topological(self.V, ft, RIGHT, to_left, bcs)
        self.mpc.finalize()
        u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        self.T_n = dolfinx.fem.Function(self.mpc.function_space)
        self.T_n.x.array[:] = t_init
        self.flux = dolfinx.fem.Constant(mesh, PETSc.ScalarType(0.0))   # W/m2 into the rock
        self.dt = dolfinx.fem.Constant(mesh, PETSc.ScalarType(dt))
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=ft)
        self.ds = ds
        a = (rho_cp / self.dt) * u * v * ufl.dx + conductivity * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx
        rhs = (rho_cp / self.dt) * self.T_n * v * ufl.dx
        if interface == "flux":
            rhs = rhs + self.flux * v * ds(INTERFACE)
        self.a = dolfinx.fem.form(a)
        self.L = dolfinx.fem.form(rhs)
        self.A = dolfinx_mpc.assemble_matrix(self.a, self.mpc, bcs=bcs)
        self.A.assemble()
        self.b = dolfinx_mpc.assemble_vector(self.L, self.mpc)
        self.solver = PETSc.KSP().create(self.comm)
        self.solver.setOperators(self.A)
        self.solver.setType(PETSc.KSP.Type.PREONLY)
        self.solver.getPC().setType(PETSc.PC.Type.LU)
        self.solver.getPC().setFactorSolverType("mumps")
        self.T = dolfinx.fem.Function(self.mpc.function_space)
        self.T.x.array[:] = t_init
        self.time = 0.0

    def step(self, flux: float | None = None):
        """One backward-Euler step; ``flux`` (W/m2 into the rock) if the interface is a flux."""
        import dolfinx.fem.petsc
        import dolfinx_mpc

        if flux is not None:
            self.flux.value = flux
        with self.b.localForm() as loc:
            loc.set(0.0)
        dolfinx_mpc.assemble_vector(self.L, self.mpc, b=self.b)
        dolfinx_mpc.apply_lifting(self.b, [self.a], [self.bcs], self.mpc)
        self.b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(self.b, self.bcs)
        self.solver.solve(self.b, self.T.vector)
        self.T.x.scatter_forward()
        self.mpc.backsubstitution(self.T.vector)
        self.T_n.x.array[:] = self.T.x.array
        self.time += self.dt_value
        return self.T

    def l2_error(self, exact, degree_raise: int = 3) -> float:
        """||T - exact||_L2 with ``exact(x, t)`` a UFL expression builder, integrated with a
        quadrature degree raised by ``degree_raise`` (the error in a richer space)."""
        import dolfinx

        x = ufl.SpatialCoordinate(self.rock.mesh)
        e = self.T - exact(x, self.time)
        form = dolfinx.fem.form(e * e * ufl.dx(metadata={"quadrature_degree": 2 + 2 * degree_raise}))
        local = dolfinx.fem.assemble_scalar(form)
        return float(np.sqrt(self.comm.allreduce(local, op=MPI.SUM)))

    def energy(self) -> float:
        """rho c_p int T dx (J per unit depth), for energy balances."""
        import dolfinx

        local = dolfinx.fem.assemble_scalar(dolfinx.fem.form(self.rho_cp * self.T * ufl.dx))
        return float(self.comm.allreduce(local, op=MPI.SUM))
