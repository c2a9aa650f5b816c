/* gouge-melt: fix rigid/clumps, LIGGGHTS' fix rigid (molecule bodies, infile) whose bodies
   can be retired in a run: melting on the fly replaces a clumped grain by a melt cluster.

   LIGGGHTS 3.8's fix rigid keeps the bodies it counted at its creation for the whole run (no
   rigid/small in Debian's build).  A body whose spheres are deleted would go on in its sums:
   coasting at its last velocity, in the kinetic energy of the fix's scalar.  retire(b) stops
   it: velocity, angular momentum, spin, force and torque zero; with no atom, no force comes
   to it again, so it stays at rest and out of every sum.  Its mass and inertia stay (fix rigid
   divides by them every step).  A restart file lists the live bodies only, so that the fix
   rigid of a resumed run (which counts the atoms of each body) reads it.  Everything else is
   fix rigid's: a run that retires nothing is fix rigid's run, bit for bit.
   GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(rigid/clumps,FixRigidClumps)
#else
#ifndef GOUGE_FIX_RIGID_CLUMPS_H
#define GOUGE_FIX_RIGID_CLUMPS_H

#include <vector>

#include "fix_rigid.h"

namespace LAMMPS_NS {

class FixRigidClumps : public FixRigid {
 public:
  FixRigidClumps(class LAMMPS *, int, char **);
  // the body of molecule id mol, or -1 (none, or retired)
  int body_of(int mol) const;
  // a live body's motion: mass, centre of mass (fix rigid's xcm, in the box or just out of it
  // before pre_neighbor remaps it) and its image flags, velocity, angular momentum about the
  // centre and moment of inertia about the z axis (the plane's)
  struct Motion { double mass, x, y, vx, vy, lz, izz; tagint image; };
  Motion motion(int b) const;
  void retire(int b);
  int retired() const { return n_retired_; }
  void write_restart_file(char *);

 private:
  std::vector<char> retired_;
  int n_retired_;
};

}

#endif
#endif
