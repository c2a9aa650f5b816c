"""gmsh builders of the wall rock (SPEC 5), imported into dolfinx with their tags.

The rock on one side of the gouge is the rectangle [0, L] x [0, depth] in its own frame:
y = 0 is the interface with the gouge and y = depth the far boundary; "below" and "above"
are the same mesh, the caller maps y to the side it wants.  The left and right edges are
periodic (gmsh setPeriodic: matching nodes), the size is graded from ``h_interface`` on the
interface to ``h_far`` at ``grading_depth`` and beyond.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

#: physical group tags (dolfinx meshtags values)
INTERFACE, FAR, LEFT, RIGHT, ROCK = 1, 2, 3, 4, 10


@dataclass
class RockMesh:
    mesh: object             # dolfinx.mesh.Mesh
    cell_tags: object
    facet_tags: object
    length: float
    depth: float


def build_rock_mesh(length: float, depth: float, h_interface: float, h_far: float, *,
                    grading_depth: float | None = None, comm=MPI.COMM_WORLD, verbose: bool = False) -> RockMesh:
    """Mesh the rock rectangle with gmsh on rank 0 and distribute it with dolfinx."""
    import gmsh
    from dolfinx.io import gmshio

    if not (0 < h_interface <= h_far and 0 < length and 0 < depth):
        raise ValueError(f"need 0 < h_interface <= h_far and positive sizes, got "
                         f"h_interface={h_interface}, h_far={h_far}, L={length}, depth={depth}")
    grading_depth = grading_depth or 0.5 * depth
    started = bool(gmsh.isInitialized()) if hasattr(gmsh, "isInitialized") else False
    if not started:
        gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
    model = gmsh.model
    model.add("rock")
    if comm.rank == 0:
        occ = model.geo
        p = [occ.addPoint(0, 0, 0), occ.addPoint(length, 0, 0), occ.addPoint(length, depth, 0),
             occ.addPoint(0, depth, 0)]
        bottom = occ.addLine(p[0], p[1])     # interface y = 0
        right = occ.addLine(p[1], p[2])
        top = occ.addLine(p[2], p[3])        # far boundary
        left = occ.addLine(p[3], p[0])
        loop = occ.addCurveLoop([bottom, right, top, left])
        surf = occ.addPlaneSurface([loop])
        occ.synchronize()
        # right edge = left edge translated by +L (node-matching periodicity)
        model.mesh.setPeriodic(1, [right], [left], [1, 0, 0, length, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
        model.addPhysicalGroup(1, [bottom], INTERFACE)
        model.setPhysicalName(1, INTERFACE, "interface")
        model.addPhysicalGroup(1, [top], FAR)
        model.setPhysicalName(1, FAR, "far")
        model.addPhysicalGroup(1, [left], LEFT)
        model.addPhysicalGroup(1, [right], RIGHT)
        model.addPhysicalGroup(2, [surf], ROCK)
        model.setPhysicalName(2, ROCK, "rock")
        dist = model.mesh.field.add("Distance")
        model.mesh.field.setNumbers(dist, "CurvesList", [bottom])
        thr = model.mesh.field.add("Threshold")
        model.mesh.field.setNumber(thr, "InField", dist)
        model.mesh.field.setNumber(thr, "SizeMin", h_interface)
        model.mesh.field.setNumber(thr, "SizeMax", h_far)
        model.mesh.field.setNumber(thr, "DistMin", 0.0)
        model.mesh.field.setNumber(thr, "DistMax", grading_depth)
        model.mesh.field.setAsBackgroundMesh(thr)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        model.mesh.generate(2)
    mesh, cell_tags, facet_tags = gmshio.model_to_mesh(model, comm, 0, gdim=2)
    model.remove()
    if not started:
        gmsh.finalize()
    return RockMesh(mesh, cell_tags, facet_tags, length, depth)


def default_depth(alpha: float, t_run: float, factor: float = 5.0) -> float:
    """Depth at which the far boundary stays at its temperature over the run: factor x the
    diffusion length sqrt(alpha t_run) of the slowest velocity."""
    return factor * float(np.sqrt(alpha * t_run))
