/* gouge-melt: fix heat/friction (see fix_heat_friction.h).

   Syntax:  fix ID group heat/friction mu <coefficient> [mu_r <coefficient>] [tol <relative tolerance>]

   Every step, after the pair style has computed the contact forces, it reads the force of
   each contact on each local atom (the pair style stores it when asked, in the fix
   "contactforces" of style contactproperty/atom), splits it into normal and tangential
   parts along the line of centres, and when the tangential force sits on the Coulomb limit
   |F_t| = mu |F_n| (LIGGGHTS clips a sliding contact to exactly that value) adds
   0.5 mu |F_n| |v_t| dt to the atom, v_t being the tangential relative velocity of the two
   surfaces at the contact point (rotation included).  A contact between two atoms of the
   same rank is handled once for both; with a ghost partner each rank handles its own atom's
   side, so no communication is needed and serial and parallel runs add the same terms.

   Outputs: per-atom scalar frictionHeat (fix property/atom, J, cumulative; dump it with
   f_frictionHeat); global scalar = total frictional heat created so far (J, sliding +
   rolling); global vector [1] = sliding part (Eq. 1), [2] = total work of the contact
   forces on the atoms' motion (J, the energy given to the contacts: elastic storage +
   every dissipation), [3] = number of sliding contacts in the last step, [4] = rolling
   part (plastic work of the rolling resistance at its limit |M_r| = mu_r R* |F_n|).

   The rolling torque of a contact is what remains of its torque on atom i once the
   torque of the tangential force is taken out: M_r = T_i + (r_i - delta/2) en x F_t. */
#include "fix_heat_friction.h"

#include <cmath>
#include <cstring>
#include <cstdlib>

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "fix_contact_property_atom.h"
#include "fix_property_atom.h"
#include "force.h"
#include "modify.h"
#include "pair_gran.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

FixHeatFriction::FixHeatFriction(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), mu_(-1.0), mu_r_(0.0), tol_(1e-9), pair_(NULL), fix_q_(NULL),
      w_slide_local_(0.0), w_roll_local_(0.0), w_contact_local_(0.0), n_sliding_local_(0.0) {
  int iarg = 3;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "mu") == 0 && iarg + 1 < narg) {
      mu_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "mu_r") == 0 && iarg + 1 < narg) {
      mu_r_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "tol") == 0 && iarg + 1 < narg) {
      tol_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else {
      error->all(FLERR, "fix heat/friction: expected 'mu <value> [mu_r <value>] [tol <value>]'");
    }
  }
  if (mu_ < 0.0) error->all(FLERR, "fix heat/friction: 'mu <value>' (>= 0) is required");
  if (!atom->radius_flag || !atom->omega_flag)
    error->all(FLERR, "fix heat/friction needs atom_style granular");
  pair_ = static_cast<PairGran *>(force->pair_match("gran", 0));
  if (pair_ == NULL) error->all(FLERR, "fix heat/friction needs pair_style gran");
  // ask the pair style to keep every contact's force (done in its init_style)
  pair_->do_store_contact_forces();
  scalar_flag = 1;
  vector_flag = 1;
  size_vector = 4;
  global_freq = 1;
  extscalar = 1;
  extvector = 1;
}

void FixHeatFriction::post_create() {
  fix_q_ = static_cast<FixPropertyAtom *>(
      modify->find_fix_property("frictionHeat", "property/atom", "scalar", 0, 0, style, false));
  if (fix_q_ == NULL) {
    const char *fixarg[9] = {"frictionHeat", "all", "property/atom", "frictionHeat", "scalar",
                             "yes", "no", "no", "0."};
    fix_q_ = modify->add_fix_property_atom(9, const_cast<char **>(fixarg), style);
  }
}

int FixHeatFriction::setmask() { return POST_FORCE; }

void FixHeatFriction::init() {
  if (force->newton_pair)
    error->all(FLERR, "fix heat/friction needs newton off (each rank sees both sides of its contacts)");
  fix_q_ = static_cast<FixPropertyAtom *>(
      modify->find_fix_property("frictionHeat", "property/atom", "scalar", 0, 0, style));
}

void FixHeatFriction::setup(int) {
  // no heat at setup: the forces of step 0 have not moved anything yet
}

void FixHeatFriction::post_force(int) {
  FixContactPropertyAtom *cf = pair_->fix_contact_forces();
  if (cf == NULL) error->all(FLERR, "fix heat/friction: the pair style stores no contact forces");
  double **x = atom->x, **v = atom->v, **omega = atom->omega;
  double *radius = atom->radius;
  int *mask = atom->mask;
  int *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const double dt = update->dt;
  double *q = fix_q_->vector_atom;
  double nslide = 0.0;
  for (int i = 0; i < nlocal; i++) {
    const int np = cf->n_partner(i);
    for (int ip = 0; ip < np; ip++) {
      const int j = atom->map(cf->partner(i, ip));
      if (j < 0) error->one(FLERR, "fix heat/friction: contact partner not found on this rank");
      // a contact between two local atoms is done once, from the side of the smaller tag,
      // for both; with a ghost partner each rank does its own atom's side
      const bool both = j < nlocal;
      if (both && tag[i] > tag[j]) continue;
      const double *h = cf->contacthistory(i, ip);   // force (3) and torque (3) on i
      // any image of j has the right velocity; the geometry uses the minimum image
      double d[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
      domain->minimum_image(d);
      const double r = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      if (r <= 0.0) continue;
      const double en[3] = {d[0] / r, d[1] / r, d[2] / r};   // from j to i
      const double fn = h[0] * en[0] + h[1] * en[1] + h[2] * en[2];
      const double ft[3] = {h[0] - fn * en[0], h[1] - fn * en[1], h[2] - fn * en[2]};
      const double ftm = sqrt(ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2]);
      const double delta = radius[i] + radius[j] - r;
      const double ai = radius[i] - 0.5 * delta, aj = radius[j] - 0.5 * delta;
      // en x F_t: the tangential torque on each atom is -(its arm) (en x F_t)
      const double ext[3] = {en[1] * ft[2] - en[2] * ft[1], en[2] * ft[0] - en[0] * ft[2],
                             en[0] * ft[1] - en[1] * ft[0]};
      // rolling torque on i (what remains of its torque); on j it is the opposite
      const double mr[3] = {h[3] + ai * ext[0], h[4] + ai * ext[1], h[5] + ai * ext[2]};
      // work of this contact's force and torque on atom i (and j) over the step
      w_contact_local_ -= (h[0] * v[i][0] + h[1] * v[i][1] + h[2] * v[i][2] +
                           h[3] * omega[i][0] + h[4] * omega[i][1] + h[5] * omega[i][2]) * dt;
      if (both) {
        double wj = -(h[0] * v[j][0] + h[1] * v[j][1] + h[2] * v[j][2]);
        for (int k = 0; k < 3; k++) wj += (-aj * ext[k] - mr[k]) * omega[j][k];
        w_contact_local_ -= wj * dt;
      }
      const double share = both ? 1.0 : 0.5;           // of the contact's heat, done here
      if (mu_r_ > 0.0) {
        const double mrm = sqrt(mr[0] * mr[0] + mr[1] * mr[1] + mr[2] * mr[2]);
        const double reff = radius[i] * radius[j] / (radius[i] + radius[j]);
        const double rlimit = mu_r_ * reff * fabs(fn);
        if (rlimit > 0.0 && fabs(mrm - rlimit) <= 1e-6 * rlimit) {
          double wr[3] = {omega[i][0] - omega[j][0], omega[i][1] - omega[j][1], omega[i][2] - omega[j][2]};
          const double wn = wr[0] * en[0] + wr[1] * en[1] + wr[2] * en[2];
          for (int k = 0; k < 3; k++) wr[k] -= wn * en[k];
          const double half = 0.5 * rlimit * sqrt(wr[0] * wr[0] + wr[1] * wr[1] + wr[2] * wr[2]) * dt;
          if (mask[i] & groupbit) q[i] += half;
          if (both && (mask[j] & groupbit)) q[j] += half;
          w_roll_local_ += 2.0 * share * half;
        }
      }
      const double limit = mu_ * fabs(fn);
      if (limit <= 0.0 || fabs(ftm - limit) > tol_ * limit) continue;
      // surface velocities at the contact point: arms -(ri - delta/2) en and +(rj - delta/2) en
      double vr[3];
      for (int k = 0; k < 3; k++) vr[k] = v[i][k] - v[j][k];
      // omega x (-a en) = -a (omega x en)
      const double wi[3] = {omega[i][1] * en[2] - omega[i][2] * en[1],
                            omega[i][2] * en[0] - omega[i][0] * en[2],
                            omega[i][0] * en[1] - omega[i][1] * en[0]};
      const double wjx[3] = {omega[j][1] * en[2] - omega[j][2] * en[1],
                             omega[j][2] * en[0] - omega[j][0] * en[2],
                             omega[j][0] * en[1] - omega[j][1] * en[0]};
      for (int k = 0; k < 3; k++) vr[k] += -ai * wi[k] - aj * wjx[k];
      const double vn = vr[0] * en[0] + vr[1] * en[1] + vr[2] * en[2];
      const double vt[3] = {vr[0] - vn * en[0], vr[1] - vn * en[1], vr[2] - vn * en[2]};
      const double vtm = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]);
      const double half = 0.5 * limit * vtm * dt;
      if (mask[i] & groupbit) q[i] += half;
      if (both && (mask[j] & groupbit)) q[j] += half;
      w_slide_local_ += 2.0 * share * half;
      nslide += share;
    }
  }
  n_sliding_local_ = nslide;
}

double FixHeatFriction::compute_scalar() {
  double local = w_slide_local_ + w_roll_local_, all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixHeatFriction::compute_vector(int n) {
  const double values[4] = {w_slide_local_, w_contact_local_, n_sliding_local_, w_roll_local_};
  double local = values[n];
  double all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}
