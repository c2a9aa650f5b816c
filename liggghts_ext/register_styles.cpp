/* The one place that reaches into a private member of LIGGGHTS: Modify::fix_map, the
   table of fix styles, has no public way to add a style in LIGGGHTS 3.8.  This narrow
   shim opens it for this translation unit only. */
#include <map>
#include <string>
#include <vector>
#include <cstdio>
#include <mpi.h>
#define private public
#include "modify.h"
#undef private
#include "lammps.h"
#include "fix_heat_friction.h"
#include "fix_melt_cluster.h"
#include "fix_clump_resume.h"
#include "fix_rigid_clumps.h"
#include "fix_balance_slabs.h"
#include "pair_gran_heat.h"
#include "register_styles.h"

using namespace LAMMPS_NS;

namespace {
template <class T>
Fix *create_fix(LAMMPS *lmp, int narg, char **arg) { return new T(lmp, narg, arg); }
}

void gouge::register_styles(LAMMPS *lmp) {
  (*lmp->modify->fix_map)["heat/friction"] = &create_fix<FixHeatFriction>;
  (*lmp->modify->fix_map)["melt/cluster"] = &create_fix<FixMeltCluster>;
  (*lmp->modify->fix_map)["clump/resume"] = &create_fix<FixClumpResume>;
  (*lmp->modify->fix_map)["rigid/clumps"] = &create_fix<FixRigidClumps>;
  (*lmp->modify->fix_map)["balance/slabs"] = &create_fix<FixBalanceSlabs>;
  gouge::register_pair_variants();   // public factory: no private access needed
}
