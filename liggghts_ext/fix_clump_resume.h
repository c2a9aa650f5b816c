/* gouge-melt: fix clump/resume, the resume of rigid clumps (fix rigid molecule ... infile)
   from a restart file with their true motion.

   LIGGGHTS' fix rigid does not keep its bodies' velocities in restart files: a new fix
   rigid computes each body's velocity and angular momentum from its atoms' velocities and
   spins, with point masses and 3D-sphere inertias (0.4 m r^2), and divides by the mass,
   centre and inertia its infile gives.  A clump's true inertia (its union of discs, uniform
   density) and centre (the union's centroid) are not its spheres', so a resumed run would
   start with other velocities.  This fix, defined before fix rigid with the rigid file the
   restart wrote (<restart>.rigid), sets the atoms' velocities and spins, for fix rigid's
   first count only, such that it finds each body's true velocity and spin; then, before the
   first force computation, puts them back (v = V + w x d, the spin w: what fix rigid had
   set).  GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(clump/resume,FixClumpResume)
#else
#ifndef GOUGE_FIX_CLUMP_RESUME_H
#define GOUGE_FIX_CLUMP_RESUME_H

#include <map>
#include <string>
#include <vector>

#include "fix.h"

namespace LAMMPS_NS {

class FixClumpResume : public Fix {
 public:
  FixClumpResume(class LAMMPS *, int, char **);
  int setmask();
  void init();
  void setup_pre_force(int);
  void pre_force(int) {}
  double compute_scalar();

 private:
  std::string file_;
  bool done_;                     // the bodies' motion was found (first init only)
  bool restored_;                 // the atoms' velocities were put back
  std::map<int, int> body_of_;    // molecule id -> body index
  std::vector<double> mass_, xcm_, ycm_, izz_;   // from the rigid file
  std::vector<double> vx_, vy_, w_;              // the bodies' true motion
  double spin_spread_;            // largest spin difference inside one body (a check)
  void read_file();
  bool unwrapped(int i, double &dx, double &dy, int &b);
};

}

#endif
#endif
