/* gouge-melt: fix heat/friction (see fix_heat_friction.h).

   Syntax:  fix ID group heat/friction mu <coefficient> [mu_r <coefficient>]
                [E <Young's modulus> nu <Poisson's ratio>] [heat coulomb|all] [tol <relative tolerance>]

   At the end of every step, with the velocities of the end of the step, it reads the force of
   each contact on each local atom (the pair style stores it when asked, in the fix
   "contactforces" of style contactproperty/atom), splits it into normal and tangential
   parts along the line of centres, and when the tangential force sits on the Coulomb limit
   |F_t| = mu |F_n| (LIGGGHTS clips a sliding contact to exactly that value) adds
   0.5 mu |F_n| |v_t| dt to the atom, v_t being the tangential relative velocity of the two
   surfaces at the contact point (rotation included).  A contact between two atoms of the
   same rank is handled once for both; with a ghost partner each rank handles its own atom's
   side, so no communication is needed and serial and parallel runs add the same terms.

   With "heat all" (needs E and nu, the Hertz model's), the heat given to the atoms is every
   dissipation of the contact model instead: for each contact and step, the energy the two
   atoms gave it, -(F.v + T.w) dt summed over both, less the energy its normal Hertz spring
   stored, f_el d(delta) with f_el = 4/3 Y* sqrt(R*) delta^3/2.  That is the Coulomb sliding
   of Eq. 1, the rolling resistance, the normal damping (restitution), and the tangential
   and rolling spring energy that the model drops when it clips a spring or a contact
   opens (counted while it is stored: it is bounded, so over a run it is the loss).

   Outputs: per-atom scalar frictionHeat (fix property/atom, J, cumulative; dump it with
   f_frictionHeat); global scalar = total heat given to the atoms so far (J); global vector
   [1] = sliding part (Eq. 1), [2] = total work of the contact forces on the atoms' motion
   (J, the energy given to the contacts: elastic storage + every dissipation), [3] = number
   of sliding contacts in the last step, [4] = rolling part (plastic work of the rolling
   resistance at its limit |M_r| = mu_r R* |F_n|), [5] = normal damping, [6] = every
   dissipation (the "heat all" total; 0 without E and nu).

   The rolling torque of a contact is what remains of its torque on atom i once the
   torque of the tangential force is taken out: M_r = T_i + (r_i - delta/2) en x F_t. */
#include "fix_heat_friction.h"

#include <cmath>
#include <cstring>
#include <cstdlib>

#include "atom.h"
#include "comm.h"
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
    : Fix(lmp, narg, arg), mu_(-1.0), mu_r_(0.0), tol_(1e-9), ystar_(0.0), all_(false),
      pair_(NULL), fix_q_(NULL), w_slide_local_(0.0), w_roll_local_(0.0), w_contact_local_(0.0),
      n_sliding_local_(0.0), w_damp_local_(0.0), w_all_local_(0.0) {
  double young = -1.0, poisson = -1.0;
  int iarg = 3;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "mu") == 0 && iarg + 1 < narg) {
      mu_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "mu_r") == 0 && iarg + 1 < narg) {
      mu_r_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "E") == 0 && iarg + 1 < narg) {
      young = atof(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "nu") == 0 && iarg + 1 < narg) {
      poisson = atof(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "heat") == 0 && iarg + 1 < narg) {
      if (strcmp(arg[iarg + 1], "all") == 0) all_ = true;
      else if (strcmp(arg[iarg + 1], "coulomb") == 0) all_ = false;
      else error->all(FLERR, "fix heat/friction: 'heat' is 'coulomb' or 'all'");
      iarg += 2;
    } else if (strcmp(arg[iarg], "tol") == 0 && iarg + 1 < narg) {
      tol_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else {
      error->all(FLERR, "fix heat/friction: expected 'mu <value> [mu_r <value>] [E <Pa> nu <value>] "
                        "[heat coulomb|all] [tol <value>]'");
    }
  }
  if ((young > 0.0) != (poisson >= 0.0))
    error->all(FLERR, "fix heat/friction: give both 'E' and 'nu' (of the Hertz model) or neither");
  if (young > 0.0) {
    if (poisson >= 0.5) error->all(FLERR, "fix heat/friction: 'nu' must be in [0, 0.5)");
    ystar_ = young / (2.0 * (1.0 - poisson * poisson));   // same material on both sides
  }
  if (all_ && ystar_ <= 0.0)
    error->all(FLERR, "fix heat/friction: 'heat all' needs 'E' and 'nu' (Hertz elastic energy)");
  if (mu_ < 0.0) error->all(FLERR, "fix heat/friction: 'mu <value>' (>= 0) is required");
  if (!atom->radius_flag || !atom->omega_flag)
    error->all(FLERR, "fix heat/friction needs atom_style granular");
  pair_ = static_cast<PairGran *>(force->pair_match("gran", 0));
  if (pair_ == NULL) error->all(FLERR, "fix heat/friction needs pair_style gran");
  // ask the pair style to keep every contact's force (done in its init_style)
  pair_->do_store_contact_forces();
  scalar_flag = 1;
  vector_flag = 1;
  size_vector = 6;
  comm_forward = 6;
  nevery = 1;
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

int FixHeatFriction::setmask() { return END_OF_STEP; }

void FixHeatFriction::init() {
  if (force->newton_pair)
    error->all(FLERR, "fix heat/friction needs newton off (each rank sees both sides of its contacts)");
  fix_q_ = static_cast<FixPropertyAtom *>(
      modify->find_fix_property("frictionHeat", "property/atom", "scalar", 0, 0, style));
}

void FixHeatFriction::setup(int) {
  // no heat at setup: the forces of step 0 have not moved anything yet
}

// Velocities at the end of the step (after the second half kick) reach the ghost atoms: the
// work of the step's contact forces is then taken at full-step velocities, F(n+1).v(n+1) dt,
// whose sum over a run is the kinetic energy change of velocity Verlet to second order (at
// half-step velocities it is first order: 5 % too much in the dense gouge).
int FixHeatFriction::pack_comm(int n, int *list, double *buf, int, int *) {
  double **v = atom->v, **omega = atom->omega;
  int m = 0;
  for (int k = 0; k < n; k++) {
    const int i = list[k];
    buf[m++] = v[i][0];
    buf[m++] = v[i][1];
    buf[m++] = v[i][2];
    buf[m++] = omega[i][0];
    buf[m++] = omega[i][1];
    buf[m++] = omega[i][2];
  }
  return 6;   // LIGGGHTS' Comm (LAMMPS of 2013) takes the datums per atom, not the total
}

void FixHeatFriction::unpack_comm(int n, int first, double *buf) {
  double **v = atom->v, **omega = atom->omega;
  int m = 0;
  for (int i = first; i < first + n; i++) {
    v[i][0] = buf[m++];
    v[i][1] = buf[m++];
    v[i][2] = buf[m++];
    omega[i][0] = buf[m++];
    omega[i][1] = buf[m++];
    omega[i][2] = buf[m++];
  }
}

void FixHeatFriction::end_of_step() {
  comm->forward_comm_fix(this);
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
      const double reff = radius[i] * radius[j] / (radius[i] + radius[j]);
      // en x F_t: the tangential torque on each atom is -(its arm) (en x F_t)
      const double ext[3] = {en[1] * ft[2] - en[2] * ft[1], en[2] * ft[0] - en[0] * ft[2],
                             en[0] * ft[1] - en[1] * ft[0]};
      // rolling torque on i (what remains of its torque); on j it is the opposite
      const double mr[3] = {h[3] + ai * ext[0], h[4] + ai * ext[1], h[5] + ai * ext[2]};
      // work of this contact's force and torque on atom i and on atom j over the step
      const double wi_work = (h[0] * v[i][0] + h[1] * v[i][1] + h[2] * v[i][2] +
                              h[3] * omega[i][0] + h[4] * omega[i][1] + h[5] * omega[i][2]) * dt;
      double wj_work = -(h[0] * v[j][0] + h[1] * v[j][1] + h[2] * v[j][2]);
      for (int k = 0; k < 3; k++) wj_work += (-aj * ext[k] - mr[k]) * omega[j][k];
      wj_work *= dt;
      w_contact_local_ -= both ? wi_work + wj_work : wi_work;
      const double share = both ? 1.0 : 0.5;           // of the contact's heat, done here
      // relative velocity of the two surfaces at the contact point: arms -(ri - delta/2) en
      // and +(rj - delta/2) en; omega x (-a en) = -a (omega x en)
      double vr[3];
      for (int k = 0; k < 3; k++) vr[k] = v[i][k] - v[j][k];
      const double wi[3] = {omega[i][1] * en[2] - omega[i][2] * en[1],
                            omega[i][2] * en[0] - omega[i][0] * en[2],
                            omega[i][0] * en[1] - omega[i][1] * en[0]};
      const double wjx[3] = {omega[j][1] * en[2] - omega[j][2] * en[1],
                             omega[j][2] * en[0] - omega[j][0] * en[2],
                             omega[j][0] * en[1] - omega[j][1] * en[0]};
      for (int k = 0; k < 3; k++) vr[k] += -ai * wi[k] - aj * wjx[k];
      const double vn = vr[0] * en[0] + vr[1] * en[1] + vr[2] * en[2];   // > 0: separating
      // Every dissipation of the contact: the energy the two atoms gave it this step less
      // what the normal Hertz spring stored, f_el d(delta) = -f_el vn dt.  What the tangential
      // and rolling springs still hold is counted too: it is lost when they are clipped or
      // the contact opens, and it is bounded, so over a run this is the contact's dissipation.
      double dissipated = 0.0, damping = 0.0;
      if (ystar_ > 0.0 && delta > 0.0) {
        const double fel = 4.0 / 3.0 * ystar_ * sqrt(reff) * delta * sqrt(delta);
        damping = -(fn - fel) * vn * dt;
        dissipated = -(wi_work + wj_work) + fel * vn * dt;
      }
      w_damp_local_ += share * damping;
      w_all_local_ += share * dissipated;
      double slide_half = 0.0, roll_half = 0.0;
      if (mu_r_ > 0.0) {
        const double mrm = sqrt(mr[0] * mr[0] + mr[1] * mr[1] + mr[2] * mr[2]);
        const double rlimit = mu_r_ * reff * fabs(fn);
        if (rlimit > 0.0 && fabs(mrm - rlimit) <= 1e-6 * rlimit) {
          double wr[3] = {omega[i][0] - omega[j][0], omega[i][1] - omega[j][1], omega[i][2] - omega[j][2]};
          const double wn = wr[0] * en[0] + wr[1] * en[1] + wr[2] * en[2];
          for (int k = 0; k < 3; k++) wr[k] -= wn * en[k];
          roll_half = 0.5 * rlimit * sqrt(wr[0] * wr[0] + wr[1] * wr[1] + wr[2] * wr[2]) * dt;
          w_roll_local_ += 2.0 * share * roll_half;
        }
      }
      const double limit = mu_ * fabs(fn);
      if (limit > 0.0 && fabs(ftm - limit) <= tol_ * limit) {
        const double vt[3] = {vr[0] - vn * en[0], vr[1] - vn * en[1], vr[2] - vn * en[2]};
        const double vtm = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]);
        slide_half = 0.5 * limit * vtm * dt;   // SPEC Eq. 1, half of it
        w_slide_local_ += 2.0 * share * slide_half;
        nslide += share;
      }
      const double half = all_ ? 0.5 * dissipated : slide_half + roll_half;
      if (mask[i] & groupbit) q[i] += half;
      if (both && (mask[j] & groupbit)) q[j] += half;
    }
  }
  n_sliding_local_ = nslide;
}

double FixHeatFriction::compute_scalar() {
  double local = all_ ? w_all_local_ : w_slide_local_ + w_roll_local_, all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixHeatFriction::compute_vector(int n) {
  const double values[6] = {w_slide_local_, w_contact_local_, n_sliding_local_, w_roll_local_,
                            w_damp_local_, w_all_local_};
  double local = values[n];
  double all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}
