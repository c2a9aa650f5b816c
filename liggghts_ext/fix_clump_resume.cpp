/* gouge-melt: fix clump/resume (see fix_clump_resume.h).  GPL-2.0-or-later, like LIGGGHTS.

   Syntax (before the fix rigid it serves, in a deck that resumed from a restart file):
     fix ID group clump/resume <rigid file>
   <rigid file>: what fix rigid ... infile wrote beside the restart file (<restart>.rigid):
   a count, then per body: molecule id, mass, xcm ycm zcm, ixx iyy izz ixy ixz iyz.

   In the plane (2D runs, fix rigid with force * on on off torque * off off on): each atom
   of a body moves as v = V + w z x d, d its offset from the body's centre, its spin w.
   fix rigid's first count gives
     vcm    = sum m v / M,
     angmom = sum m (d x v)_z + 0.4 sum m r^2 w_atom.
   With the atoms set to v' = V + u + w z x d, u = -w z x c (c = sum m d / M, the spheres'
   centre about the body's) and w' = w + delta,
     delta = (I w - M (c x (V + u))_z - w sum m d^2 - w 0.4 sum m r^2) / (0.4 sum m r^2),
   it finds vcm = V and angmom = I w exactly (I and M: the rigid file's).  The scalar is the
   largest spread of the atoms' spins inside one body found (0 for a body set by fix rigid). */
#include "fix_clump_resume.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "modify.h"

using namespace LAMMPS_NS;
using namespace FixConst;

FixClumpResume::FixClumpResume(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), done_(false), restored_(false), spin_spread_(0.0) {
  if (narg != 4) error->all(FLERR, "Illegal fix clump/resume command: fix ID group clump/resume <rigid file>");
  file_ = arg[3];
  for (int i = 0; i < modify->nfix; i++)
    if (strncmp(modify->fix[i]->style, "rigid", 5) == 0)
      error->all(FLERR, "fix clump/resume must be defined before fix rigid (which reads the atoms' velocities "
                        "in its first init)");
  if (!atom->molecule_flag || !atom->radius_flag || !atom->omega_flag || !atom->rmass_flag)
    error->all(FLERR, "fix clump/resume needs molecule ids, radius, omega and per-atom masses");
  scalar_flag = 1;
  global_freq = 1;
  extscalar = 0;
}

int FixClumpResume::setmask() { return PRE_FORCE; }

void FixClumpResume::read_file() {
  int n = 0;
  std::vector<double> rows;
  if (comm->me == 0) {
    FILE *fp = fopen(file_.c_str(), "r");
    if (!fp) error->one(FLERR, ("fix clump/resume: cannot open " + file_).c_str());
    char line[1024];
    bool counted = false;
    while (fgets(line, sizeof line, fp)) {
      char *s = line + strspn(line, " \t\r\n");
      if (*s == '\0' || *s == '#') continue;
      if (!counted) { n = atoi(s); counted = true; continue; }
      double v[11];
      if (sscanf(s, "%lg %lg %lg %lg %lg %lg %lg %lg %lg %lg %lg", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5],
                 &v[6], &v[7], &v[8], &v[9], &v[10]) != 11)
        error->one(FLERR, ("fix clump/resume: a line of " + file_ + " has not 11 values").c_str());
      rows.insert(rows.end(), v, v + 11);
    }
    fclose(fp);
    if ((int)rows.size() != 11 * n) error->one(FLERR, ("fix clump/resume: " + file_ + " holds other than its count of bodies").c_str());
  }
  MPI_Bcast(&n, 1, MPI_INT, 0, world);
  rows.resize(11 * n);
  MPI_Bcast(rows.data(), 11 * n, MPI_DOUBLE, 0, world);
  body_of_.clear();
  mass_.assign(n, 0); xcm_.assign(n, 0); ycm_.assign(n, 0); izz_.assign(n, 0);
  for (int b = 0; b < n; b++) {
    const double *r = &rows[11 * b];
    body_of_[(int)llround(r[0])] = b;
    mass_[b] = r[1]; xcm_[b] = r[2]; ycm_[b] = r[3]; izz_[b] = r[7];
  }
}

// offset of local atom i from its body's centre (minimum image: a clump is far smaller than
// the box), and its body; false for an atom of no body
bool FixClumpResume::unwrapped(int i, double &dx, double &dy, int &b) {
  if (!(atom->mask[i] & groupbit)) return false;
  std::map<int, int>::const_iterator it = body_of_.find(atom->molecule[i]);
  if (it == body_of_.end()) return false;
  b = it->second;
  double d[3] = {atom->x[i][0] - xcm_[b], atom->x[i][1] - ycm_[b], 0.0};
  domain->minimum_image(d);
  dx = d[0];
  dy = d[1];
  return true;
}

void FixClumpResume::init() {
  if (done_) return;
  read_file();
  const int nb = (int)mass_.size();
  enum { M, MX, MY, MD2, MR2, PX, PY, MW, NS };
  std::vector<double> s(NS * nb, 0.0), all(NS * nb, 0.0);
  std::vector<double> wlo(nb, INFINITY), whi(nb, -INFINITY), alo(nb), ahi(nb);
  double **v = atom->v, **om = atom->omega;
  for (int i = 0; i < atom->nlocal; i++) {
    double dx, dy;
    int b;
    if (!unwrapped(i, dx, dy, b)) continue;
    const double m = atom->rmass[i], w = om[i][2], r = atom->radius[i];
    double *q = &s[NS * b];
    q[M] += m; q[MX] += m * dx; q[MY] += m * dy; q[MD2] += m * (dx * dx + dy * dy);
    q[MR2] += 0.4 * m * r * r;
    q[PX] += m * (v[i][0] + w * dy);             // V = v - w z x d
    q[PY] += m * (v[i][1] - w * dx);
    q[MW] += m * w;
    if (w < wlo[b]) wlo[b] = w;
    if (w > whi[b]) whi[b] = w;
  }
  MPI_Allreduce(s.data(), all.data(), NS * nb, MPI_DOUBLE, MPI_SUM, world);
  MPI_Allreduce(wlo.data(), alo.data(), nb, MPI_DOUBLE, MPI_MIN, world);
  MPI_Allreduce(whi.data(), ahi.data(), nb, MPI_DOUBLE, MPI_MAX, world);
  vx_.assign(nb, 0); vy_.assign(nb, 0); w_.assign(nb, 0);
  std::vector<double> ux(nb), uy(nb), dw(nb);
  spin_spread_ = 0.0;
  for (int b = 0; b < nb; b++) {
    const double *q = &all[NS * b];
    if (!(q[M] > 0)) error->all(FLERR, ("fix clump/resume: a body of " + file_ + " has no atom here").c_str());
    if (std::fabs(q[M] - mass_[b]) > 1e-12 * mass_[b])
      error->all(FLERR, ("fix clump/resume: the atoms' mass of a body differs from " + file_ + "'s").c_str());
    if (ahi[b] - alo[b] > spin_spread_) spin_spread_ = ahi[b] - alo[b];
    const double Mb = q[M], cx = q[MX] / Mb, cy = q[MY] / Mb;
    vx_[b] = q[PX] / Mb; vy_[b] = q[PY] / Mb; w_[b] = q[MW] / Mb;
    const double w = w_[b];
    ux[b] = w * cy;                              // u = -w z x c
    uy[b] = -w * cx;
    const double vx = vx_[b] + ux[b], vy = vy_[b] + uy[b];
    dw[b] = (izz_[b] * w - Mb * (cx * vy - cy * vx) - w * q[MD2] - w * q[MR2]) / q[MR2];
  }
  for (int i = 0; i < atom->nlocal; i++) {
    double dx, dy;
    int b;
    if (!unwrapped(i, dx, dy, b)) continue;
    v[i][0] = vx_[b] + ux[b] - w_[b] * dy;
    v[i][1] = vy_[b] + uy[b] + w_[b] * dx;
    om[i][0] = om[i][1] = 0.0;
    om[i][2] = w_[b] + dw[b];
  }
  done_ = true;
}

// before the first force computation: the atoms move with their bodies again (what fix
// rigid's set_v gives them), ghosts too
void FixClumpResume::setup_pre_force(int) {
  if (!done_ || restored_) return;
  double **v = atom->v, **om = atom->omega;
  for (int i = 0; i < atom->nlocal; i++) {
    double dx, dy;
    int b;
    if (!unwrapped(i, dx, dy, b)) continue;
    v[i][0] = vx_[b] - w_[b] * dy;
    v[i][1] = vy_[b] + w_[b] * dx;
    om[i][2] = w_[b];
  }
  comm->forward_comm();
  restored_ = true;
}

double FixClumpResume::compute_scalar() { return spin_spread_; }
