/* gouge-melt: fix heat/friction (see fix_heat_friction.h).

   Syntax:  fix ID group heat/friction [heat coulomb|all] [tol <relative tolerance>]
                [melt_type <atom type>]

   The Coulomb and rolling coefficients are the pair style's own, per pair of atom types
   (its property/global tables coefficientFriction and coefficientRollingFriction), read
   at init: a frictionless type pair (melt) has no Coulomb limit and gives no Eq. 1 heat.

   It needs pair_style gran with one of the project's compiled variants (pair_gran_heat.cpp:
   model hertz, tangential history, rolling_friction off or epsd2, no cohesion, default
   surface).  That pair style hands every contact's forces to FixHeatFriction::contact()
   once per step, right where it computed them.  A contact whose tangential force sits on
   the Coulomb limit |F_t| = mu |F_n| (LIGGGHTS clips a sliding contact to exactly that
   value, found within tol) gives mu |F_n| |v_t| dt, half to each atom (SPEC Eq. 1), v_t
   being the tangential relative velocity of the two surfaces at the contact point
   (rotation included).  A contact between two atoms of the same rank is handled once for
   both; with a ghost partner each rank handles its own atom's side, so serial and
   parallel runs add the same terms and no communication is needed.

   With "heat all", the heat given to the atoms is every
   dissipation of the contact model instead: for each contact and step, the energy the two
   atoms gave it, -(F.v + T.w) dt summed over both, less the energy its normal Hertz spring
   stored, f_el d(delta) with f_el = kn delta, the pair's own Hertz stiffness.  That is the Coulomb sliding
   of Eq. 1, the rolling resistance, the normal damping (restitution), and the tangential
   and rolling spring energy that the model drops when it clips a spring or a contact
   opens (counted while it is stored: it is bounded, so over a run it is the loss).

   Velocities.  The pair style sees v(n+1/2), the velocities after the first half kick.
   Velocity Verlet's kinetic energy change over a step is exactly F(n+1).v(n+1) dt, with
   the velocities after the second half kick, so the work is taken at v(n+1): pre_force
   saves v and w, the pair loop sums per atom the forces and torques of its contacts (and
   their normal and normal-elastic parts), and end_of_step adds the work done during the
   second half kick, (sum F).(v(n+1) - v(n+1/2)) dt and the like.  For the per-atom heat
   ("heat all") each contact of the step is kept (its two atoms, force less its elastic
   part, two torques) and its kick term is shared half and half, with the ghost atoms'
   velocity changes sent by their owners (one forward communication per step).  So the
   totals [2], [5], [6] and each atom's heat are those of full-step velocities, to
   rounding.  The contacts at the Coulomb or rolling limit are listed too, with their slip
   velocity and relative rotation at v(n+1/2): end_of_step takes |v_t| and |w_rel| after
   the kick, so the sliding [1] and rolling [4] terms are full-step as well.

   Outputs: per-atom scalar frictionHeat (fix property/atom, J, cumulative; dump it with
   f_frictionHeat); global scalar = total heat given to the atoms so far (J); global vector
   [1] = sliding part (Eq. 1), [2] = total work of the contact forces on the atoms' motion
   (J, the energy given to the contacts: elastic storage + every dissipation), [3] = number
   of sliding contacts in the last step, [4] = rolling part (plastic work of the rolling
   resistance at its limit |M_r| = mu_r R* |F_n|), [5] = normal damping, [6] = every
   dissipation (the "heat all" total), [7] = the part of [6] at contacts with an atom of type
   melt_type (keyword 'melt_type <type>': the melt's contacts, counted with its viscous
   dissipation; 0 without the keyword).

   The rolling torque of a contact is what remains of its torque on atom i once the
   torque of the tangential force is taken out: M_r = T_i + (r_i - delta/2) en x F_t. */
#include "fix_heat_friction.h"

#include <cmath>
#include <cstring>
#include <cstdlib>
#include <cstdio>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_property_atom.h"
#include "fix_property_global.h"
#include "fix_melt_cluster.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "pair_gran.h"
#include "pair_gran_heat.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

FixHeatFriction::FixHeatFriction(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), stride_(0), mu_(NULL), mu_r_(NULL), rolling_(false), type_(NULL),
      melt_(NULL),
      dash_(NULL), tol_(1e-9), all_(false),
      fix_q_(NULL), dt_(0.0), nlocal_(0), groupbit_(0), q_(NULL), mask_(NULL), nmax_(0),
      v0_(NULL), dv_(NULL), pairs_(NULL), loads_(NULL), ncontacts_(0), capacity_(0), slides_(NULL), rolls_(NULL),
      nslide_(0), slide_cap_(0), nroll_(0), roll_cap_(0),
      slide_lo_(0.0), slide_hi_(0.0), roll_lo_(0.0), roll_hi_(0.0), w_slide_local_(0.0), w_roll_local_(0.0), w_contact_local_(0.0),
      n_sliding_local_(0.0), n_sliding_step_(0.0), w_damp_local_(0.0), w_all_local_(0.0),
      melt_type_(0), w_melt_local_(0.0) {
  int iarg = 3;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "heat") == 0 && iarg + 1 < narg) {
      if (strcmp(arg[iarg + 1], "all") == 0) all_ = true;
      else if (strcmp(arg[iarg + 1], "coulomb") == 0) all_ = false;
      else error->all(FLERR, "fix heat/friction: 'heat' is 'coulomb' or 'all'");
      iarg += 2;
    } else if (strcmp(arg[iarg], "melt_type") == 0 && iarg + 1 < narg) {
      melt_type_ = atoi(arg[iarg + 1]);
      if (melt_type_ < 0 || melt_type_ > atom->ntypes)
        error->all(FLERR, "fix heat/friction: 'melt_type' is an atom type (or 0: none)");
      iarg += 2;
    } else if (strcmp(arg[iarg], "tol") == 0 && iarg + 1 < narg) {
      tol_ = atof(arg[iarg + 1]);
      iarg += 2;
    } else {
      char msg[256];
      snprintf(msg, sizeof msg, "fix heat/friction: unknown keyword '%s'; allowed: 'heat coulomb|all', "
               "'tol <value>', 'melt_type <type>' (the friction coefficients are the pair style's tables)", arg[iarg]);
      error->all(FLERR, msg);
    }
  }
  if (!(tol_ >= 0.0 && tol_ < 1.0)) error->all(FLERR, "fix heat/friction: 'tol' must be in [0, 1)");
  slide_lo_ = (1.0 - tol_) * (1.0 - tol_);
  slide_hi_ = (1.0 + tol_) * (1.0 + tol_);
  roll_lo_ = (1.0 - 1e-6) * (1.0 - 1e-6);
  roll_hi_ = (1.0 + 1e-6) * (1.0 + 1e-6);
  if (!atom->radius_flag || !atom->omega_flag)
    error->all(FLERR, "fix heat/friction needs atom_style granular");
  if (force->pair_match("gran", 0) == NULL) error->all(FLERR, "fix heat/friction needs pair_style gran");
  scalar_flag = 1;
  vector_flag = 1;
  size_vector = 7;
  comm_forward = 3;
  nevery = 1;
  global_freq = 1;
  extscalar = 1;
  extvector = 1;
}

FixHeatFriction::~FixHeatFriction() {
  memory->destroy(mu_);
  memory->destroy(mu_r_);
  memory->destroy(v0_);
  memory->destroy(dv_);
  memory->destroy(pairs_);
  memory->destroy(loads_);
  memory->destroy(slides_);
  memory->destroy(rolls_);
}

void FixHeatFriction::grow_limits(double *&list, int &cap, int width, const char *name) {
  cap = cap > 0 ? 2 * cap : atom->nmax / 4 + 64;
  memory->grow(list, width * cap, name);
}

void FixHeatFriction::grow_contacts() {
  capacity_ = capacity_ > 0 ? 2 * capacity_ : 4 * atom->nmax + 64;
  memory->grow(pairs_, 2 * capacity_, "heat/friction:pairs");
  memory->grow(loads_, LOAD * capacity_, "heat/friction:loads");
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

int FixHeatFriction::setmask() { return PRE_FORCE | END_OF_STEP; }

void FixHeatFriction::init() {
  if (domain->dimension != 2)
    error->all(FLERR, "fix heat/friction is written for 2D runs (dimension 2 with fix enforce2d)");
  if (force->newton_pair)
    error->all(FLERR, "fix heat/friction needs newton off (each rank sees both sides of its contacts)");
  if (modify->n_fixes_style("heat/friction") != 1)
    error->all(FLERR, "fix heat/friction: only one such fix can be defined");
  PairGran *pair = static_cast<PairGran *>(force->pair_match("gran", 0));
  if (pair == NULL) error->all(FLERR, "fix heat/friction needs pair_style gran");
  if (!gouge::has_heat_variant(pair->hashcode())) {
    char msg[512];
    snprintf(msg, sizeof msg,
             "fix heat/friction: pair_style gran's contact model (hash %lld) is not one the "
             "project compiles with the heat hook; allowed: %s",
             (long long)pair->hashcode(), gouge::heat_variants_description());
    error->all(FLERR, msg);
  }
  fix_q_ = static_cast<FixPropertyAtom *>(
      modify->find_fix_property("frictionHeat", "property/atom", "scalar", 0, 0, style));
  melt_ = static_cast<FixMeltCluster *>(modify->find_fix_style_strict("melt/cluster", 0));
  // the pair style's coefficients per type pair
  const int nt = atom->ntypes;
  stride_ = nt + 1;
  memory->destroy(mu_);
  memory->destroy(mu_r_);
  memory->create(mu_, stride_ * stride_, "heat/friction:mu");
  memory->create(mu_r_, stride_ * stride_, "heat/friction:mu_r");
  rolling_ = gouge::heat_variant_has_rolling(pair->hashcode());
  FixPropertyGlobal *fric = static_cast<FixPropertyGlobal *>(modify->find_fix_property(
      "coefficientFriction", "property/global", "peratomtypepair", nt, nt, style));
  FixPropertyGlobal *roll = rolling_ ? static_cast<FixPropertyGlobal *>(modify->find_fix_property(
      "coefficientRollingFriction", "property/global", "peratomtypepair", nt, nt, style)) : NULL;
  for (int a = 0; a < stride_ * stride_; a++) mu_[a] = mu_r_[a] = 0.0;
  for (int a = 1; a <= nt; a++)
    for (int b = 1; b <= nt; b++) {
      mu_[a * stride_ + b] = fric->compute_array(a - 1, b - 1);
      if (roll) mu_r_[a * stride_ + b] = roll->compute_array(a - 1, b - 1);
    }
}

void FixHeatFriction::setup(int) {
  // no heat at setup: the forces of step 0 have not moved anything yet (and the pair
  // style does not call contact() then: shearupdate is off)
}

// Before the pair style: the velocities it will see, per-atom sums set to zero.
void FixHeatFriction::pre_force(int) {
  nlocal_ = atom->nlocal;
  if (atom->nmax > nmax_) {
    nmax_ = atom->nmax;
    memory->destroy(v0_);
    memory->destroy(dv_);
    memory->create(v0_, 3 * nmax_, "heat/friction:v0");
    memory->create(dv_, 3 * nmax_, "heat/friction:dv");
  }
  dt_ = update->dt;
  groupbit_ = groupbit;
  mask_ = atom->mask;
  type_ = atom->type;
  dash_ = melt_ ? melt_->dashpot_dv() : NULL;
  q_ = fix_q_->vector_atom;
  double **v = atom->v, **omega = atom->omega;
  for (int i = 0; i < nlocal_; i++) {
    double *s = v0_ + 3 * i;
    s[0] = v[i][0];
    s[1] = v[i][1];
    s[2] = omega[i][2];
  }
  n_sliding_step_ = 0.0;
  ncontacts_ = 0;
  nslide_ = 0;
  nroll_ = 0;
}

// After the second half kick: the work the contacts did during the kick, exactly.  With
// d = v(n+1) - v(n+1/2) (and likewise for omega) of each atom, a contact's force and torques
// did (F_i.(d_i - d_j) + T_i.dw_i + T_j.dw_j) dt more work than at v(n+1/2), its normal
// spring stored f_el e_n.(d_i - d_j) dt more, its damping did f_d e_n.(d_i - d_j) dt more.
// The heat of a contact, its work less its storage, is shared half and half between its two
// atoms, so each contact needs the d of both: the ghost atoms' come from their owners.
void FixHeatFriction::end_of_step() {
  double **v = atom->v, **omega = atom->omega;
  const double dt = update->dt;
  for (int i = 0; i < nlocal_; i++) {
    const double *s = v0_ + 3 * i;
    double *d = dv_ + 3 * i;
    d[0] = v[i][0] - s[0];
    d[1] = v[i][1] - s[1];
    d[2] = omega[i][2] - s[2];
  }
  comm->forward_comm_fix(this);
  double work = 0.0, stored = 0.0, damp = 0.0;
  for (int c = 0; c < ncontacts_; c++) {
    const int i = pairs_[2 * c], j = pairs_[2 * c + 1];
    const double *l = loads_ + LOAD * c;
    const double *di = dv_ + 3 * i, *dj = dv_ + 3 * j;
    const double dd0 = di[0] - dj[0], dd1 = di[1] - dj[1];
    const double kick = l[0] * dd0 + l[1] * dd1 + l[4] * di[2] + l[5] * dj[2];
    const double dn = l[2] * dd0 + l[3] * dd1;
    const bool both = j < nlocal_;
    const double share = both ? 1.0 : 0.5;
    work += share * kick;
    stored += share * l[6] * dn;
    damp += share * l[7] * dn;
    if (all_) give(i, j, 0.5 * (l[6] * dn - kick) * dt);
    if (melt_contact(i, j)) w_melt_local_ += share * (l[6] * dn - kick) * dt;
  }
  for (int r = 0; r < nslide_; r++) {
    const double *sl = slides_ + SLIDE * r;
    const int c = (int)sl[0];
    const double *en = loads_ + LOAD * c + 2;
    const double *di = dv_ + 3 * pairs_[2 * c], *dj = dv_ + 3 * pairs_[2 * c + 1];
    const double cri = sl[4], crj = sl[5];
    // change of v_i - v_j - cri (w_i x en) - crj (w_j x en), w along z
    double vt[2];
    vt[0] = sl[2] + di[0] - dj[0] - cri * -(di[2] * en[1]) - crj * -(dj[2] * en[1]);
    vt[1] = sl[3] + di[1] - dj[1] - cri * (di[2] * en[0]) - crj * (dj[2] * en[0]);
    w_slide_local_ += limit_heat(c, sl[1], vt, dt);
  }
  for (int r = 0; r < nroll_; r++) {
    const double *rl = rolls_ + ROLL * r;
    const int c = (int)rl[0];
    const int i = pairs_[2 * c], j = pairs_[2 * c + 1];
    const double wr = rl[2] + dv_[3 * i + 2] - dv_[3 * j + 2];
    const double half = 0.5 * rl[1] * sqrt(wr * wr) * dt;
    if (!all_) give(i, j, half);
    w_roll_local_ += (j < nlocal_ ? 2.0 : 1.0) * half;
  }
  w_contact_local_ -= work * dt;
  w_damp_local_ -= damp * dt;
  w_all_local_ += (stored - work) * dt;
  n_sliding_local_ = n_sliding_step_;
}

// A contact at its Coulomb or rolling limit: heat limit |rel_t| dt, half to each atom
// ("heat coulomb"), rel_t being rel without its part along the contact normal.  Returns
// what this rank adds to the global sum (the whole, or its half with a ghost partner).
double FixHeatFriction::limit_heat(int c, double limit, double *rel, double dt) {
  const double *en = loads_ + LOAD * c + 2;
  const double rn = rel[0] * en[0] + rel[1] * en[1];
  rel[0] -= rn * en[0];
  rel[1] -= rn * en[1];
  const double half = 0.5 * limit * sqrt(rel[0] * rel[0] + rel[1] * rel[1]) * dt;
  const int i = pairs_[2 * c], j = pairs_[2 * c + 1];
  if (!all_) give(i, j, half);
  return (j < nlocal_ ? 2.0 : 1.0) * half;
}

int FixHeatFriction::pack_comm(int n, int *list, double *buf, int, int *) {
  int m = 0;
  for (int k = 0; k < n; k++) {
    const double *d = dv_ + 3 * list[k];
    for (int c = 0; c < 3; c++) buf[m++] = d[c];
  }
  return 3;   // LIGGGHTS' Comm (LAMMPS of 2013) takes the datums per atom, not the total
}

void FixHeatFriction::unpack_comm(int n, int first, double *buf) {
  int m = 0;
  for (int i = first; i < first + n; i++) {
    double *d = dv_ + 3 * i;
    for (int c = 0; c < 3; c++) d[c] = buf[m++];
  }
}

double FixHeatFriction::compute_scalar() {
  double local = all_ ? w_all_local_ : w_slide_local_ + w_roll_local_, all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixHeatFriction::compute_vector(int n) {
  const double values[7] = {w_slide_local_, w_contact_local_, n_sliding_local_, w_roll_local_,
                            w_damp_local_, w_all_local_, w_melt_local_};
  double local = values[n];
  double all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixHeatFriction::memory_usage() {
  return 6.0 * sizeof(double) * nmax_ + (2.0 * sizeof(int) + LOAD * sizeof(double)) * capacity_;
}
