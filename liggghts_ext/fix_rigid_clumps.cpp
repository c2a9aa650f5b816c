/* gouge-melt: fix rigid/clumps (see fix_rigid_clumps.h).  GPL-2.0-or-later, like LIGGGHTS.

   Syntax: that of fix rigid (fix ID group rigid/clumps molecule ... infile <file>). */
#include "fix_rigid_clumps.h"

#include <cstdio>
#include <cstring>

#include "comm.h"
#include "error.h"
#include "update.h"

using namespace LAMMPS_NS;

namespace {
// fix rigid's constructor sets its bodies up only for the style name "rigid" (its variants
// derived from it set up their own): it is given that name, and the fix takes its own after
char *own_style = NULL;
char **as_rigid(char **arg) {
  static char rigid[] = "rigid";
  own_style = arg[2];
  arg[2] = rigid;
  return arg;
}
}

FixRigidClumps::FixRigidClumps(LAMMPS *lmp, int narg, char **arg)
    : FixRigid(lmp, narg, as_rigid(arg)), n_retired_(0) {
  arg[2] = own_style;
  delete[] style;
  style = new char[strlen(own_style) + 1];
  strcpy(style, own_style);
  if (narg < 4 || strcmp(arg[3], "molecule") != 0)
    error->all(FLERR, "fix rigid/clumps: bodies by molecule id only (fix ID group rigid/clumps molecule ...)");
  retired_.assign(nbody, 0);
}

int FixRigidClumps::body_of(int mol) const {
  if (mol < 1 || mol > maxmol) return -1;
  const int b = mol2body[mol];
  return b >= 0 && !retired_[b] ? b : -1;
}

FixRigidClumps::Motion FixRigidClumps::motion(int b) const {
  Motion m;
  m.mass = masstotal[b];
  m.x = xcm[b][0];
  m.y = xcm[b][1];
  m.image = imagebody[b];
  m.vx = vcm[b][0];
  m.vy = vcm[b][1];
  m.lz = angmom[b][2];
  // I_zz in space coordinates: sum over the principal axes e_k of I_k (e_k . z)^2
  m.izz = inertia[b][0] * ex_space[b][2] * ex_space[b][2] + inertia[b][1] * ey_space[b][2] * ey_space[b][2] +
          inertia[b][2] * ez_space[b][2] * ez_space[b][2];
  return m;
}

void FixRigidClumps::retire(int b) {
  if (retired_[b]) return;
  for (int k = 0; k < 3; k++) {
    vcm[b][k] = angmom[b][k] = omega[b][k] = fcm[b][k] = torque[b][k] = 0.0;
    langextra[b][k] = langextra[b][k + 3] = 0.0;
  }
  retired_[b] = 1;
  n_retired_++;
}

// fix rigid's rigid file (same format: infile), without the retired bodies
void FixRigidClumps::write_restart_file(char *file) {
  if (comm->me) return;
  char outfile[512];
  snprintf(outfile, sizeof outfile, "%s.rigid", file);
  FILE *fp = fopen(outfile, "w");
  if (fp == NULL) {
    static char msg[600];
    snprintf(msg, sizeof msg, "fix rigid/clumps: cannot open %s", outfile);
    error->one(FLERR, msg);
  }
  fprintf(fp, "# fix rigid mass, COM, inertia tensor info for %d bodies on timestep " BIGINT_FORMAT
          " (fix rigid/clumps: %d retired bodies left out)\n\n", nbody - n_retired_, update->ntimestep, n_retired_);
  fprintf(fp, "%d\n", nbody - n_retired_);
  for (int b = 0; b < nbody; b++) {
    if (retired_[b]) continue;
    // I = P diag(I_k) P^T, P's columns the principal axes
    double is[3][3];
    for (int r = 0; r < 3; r++)
      for (int c = 0; c < 3; c++)
        is[r][c] = inertia[b][0] * ex_space[b][r] * ex_space[b][c] + inertia[b][1] * ey_space[b][r] * ey_space[b][c] +
                   inertia[b][2] * ez_space[b][r] * ez_space[b][c];
    fprintf(fp, "%d %-1.16e %-1.16e %-1.16e %-1.16e %-1.16e %-1.16e %-1.16e %-1.16e %-1.16e %-1.16e\n", body2mol[b],
            masstotal[b], xcm[b][0], xcm[b][1], xcm[b][2], is[0][0], is[1][1], is[2][2], is[0][1], is[0][2], is[1][2]);
  }
  fclose(fp);
}
