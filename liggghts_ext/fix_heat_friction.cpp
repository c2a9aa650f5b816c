/* gouge-melt: fix heat/friction (see fix_heat_friction.h).

   Syntax:  fix ID group heat/friction [heat coulomb|all] [tol <relative tolerance>]
                [wall <group> every <N>]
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
   saves v and w; in the pair loop each contact's work and heat at v(n+1/2) are counted and
   each of its two atoms sums what acts on it (force, torque, elastic and damping normal
   forces, and the derivatives of the Coulomb and rolling heat by its velocity and spin);
   end_of_step adds, atom by atom, the work of those sums during the second half kick,
   (sum F).(v(n+1) - v(n+1/2)) dt and the like.  No contact is stored, no ghost value
   is needed, nothing is communicated.  The totals [2], [5], [6] are those of full-step
   velocities to rounding; the sliding [1] and rolling [4] terms too, in 2D exactly unless a
   contact's slip or relative spin reverses within the half kick (the kick is linear in
   |v_t|: 1.4e-4 and 2.2e-4 of [1] and [4] over 10 000 steps of dry_H45).  A contact's heat
   at v(n+1/2) goes half to each atom; the half kick's correction goes to the atom whose
   velocity it changed (its own side of the contact).  That is the one difference from the
   former per-contact version (which shared the correction half and half): 0.16 % rms of
   the per-atom heat after 10 000 steps of dry_H45, the sum unchanged to 7e-12.  Runs with
   fix melt/cluster take their melt contacts one by one as before (the heat of a contact
   with a melt sphere goes to the melt side), with one forward communication per step.

   Wall keyword 'wall <group> every <N>': the power -(F.v(n+1)) that the contacts of the
   group's atoms take from them (the power the wall gives the grains), and the force on the
   group, summed every step and averaged over windows of N steps ending at multiples of N
   (f_ID[8], [9], [10]: the last complete window); one reduction per window instead of
   per-step global sums in the deck.

   Outputs: per-atom scalar frictionHeat (fix property/atom, J, cumulative; dump it with
   f_frictionHeat); global scalar = total heat given to the atoms so far (J); global vector
   [1] = sliding part (Eq. 1), [2] = total work of the contact forces on the atoms' motion
   (J, the energy given to the contacts: elastic storage + every dissipation), [3] = number
   of sliding contacts in the last step, [4] = rolling part (plastic work of the rolling
   resistance at its limit |M_r| = mu_r R* |F_n|), [5] = normal damping, [6] = every
   dissipation (the "heat all" total), [7] = the part of [6] at contacts with an atom of type
   melt_type (keyword 'melt_type <type>': the melt's contacts, counted with its viscous
   dissipation; 0 without the keyword), [8] = mean power the wall group's contacts give the
   grains, [9], [10] = mean x and y force on the wall group (keyword 'wall'; 0 without it),
   [11] = heat conducted into atoms outside the conduction group (the walls, held at T0;
   keyword 'conduct <group> <k_c> <c_p> <T0> <time_scale>': per-atom conductedHeat, J,
   cumulative, the heat each atom of the group received by conduction; its temperature
   T0 + (frictionHeat + conductedHeat) / (m c_p)).

   The rolling torque of a contact is what remains of its torque on atom i once the
   torque of the tangential force is taken out: M_r = T_i + (r_i - delta/2) en x F_t. */
#include "fix_heat_friction.h"

#include <algorithm>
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
#include "group.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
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
      v0_(NULL), dv_(NULL), acc_(NULL), accx_(NULL), rare_mark_(NULL), records_(false), pairs_(NULL), loads_(NULL), ncontacts_(0),
      capacity_(0), wallbit_(0), wall_every_(0),
      slide_lo_(0.0), slide_hi_(0.0), roll_lo_(0.0), roll_hi_(0.0), w_slide_local_(0.0), w_roll_local_(0.0), w_contact_local_(0.0),
      n_sliding_local_(0.0), n_sliding_step_(0.0), w_damp_local_(0.0), w_all_local_(0.0),
      melt_type_(0), melt_here_(false), melt_scanned_(false), w_melt_local_(0.0), conduct_(false), k_c_(0.0), cp_(0.0), t0_(0.0), tscale_(1.0),
      kdt_(0.0), fix_c_(NULL), c_(NULL), temp_(NULL), links_(NULL), kmax_(NULL), tmax_(0), comm_mode_(0), rigid_mass_(NULL), bodybit_(0), maxmol_(0),
      to_walls_local_(0.0), cbit_(0), melting_(false), t_melt_(0.0), latent_(0.0), fix_f_(NULL),
      fix_m_(NULL), mineral_(NULL) {
  for (int k = 0; k < 4; k++) wall_sum_[k] = 0.0;
  for (int k = 0; k < 3; k++) wall_mean_[k] = 0.0;
  mode_ = 15;                      // every option on until pre_force knows better
  forcedbit_ = ~0;                 // every atom keeps its own sums until init() knows better
  fsum_ = false;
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
    } else if (strcmp(arg[iarg], "wall") == 0 && iarg + 3 < narg && strcmp(arg[iarg + 2], "every") == 0) {
      const int g = group->find(arg[iarg + 1]);
      if (g < 0) error->all(FLERR, "fix heat/friction: 'wall <group> every <N>': no such group");
      wallbit_ = group->bitmask[g];
      wall_every_ = atoi(arg[iarg + 3]);
      if (wall_every_ < 1) error->all(FLERR, "fix heat/friction: 'wall <group> every <N>': N >= 1");
      iarg += 4;
    } else if (strcmp(arg[iarg], "conduct") == 0 && iarg + 5 < narg) {
      conduct_ = true;
      const int g = group->find(arg[iarg + 1]);
      if (g < 0) error->all(FLERR, "fix heat/friction: 'conduct <group> ...': no such group");
      cbit_ = group->bitmask[g];
      k_c_ = atof(arg[iarg + 2]);
      cp_ = atof(arg[iarg + 3]);
      t0_ = atof(arg[iarg + 4]);
      tscale_ = atof(arg[iarg + 5]);
      if (!(k_c_ >= 0.0) || !(cp_ > 0.0) || !(t0_ > 0.0) || !(tscale_ > 0.0))
        error->all(FLERR, "fix heat/friction: 'conduct <group> <k_c W/K> <c_p J/kg/K> <T0 K> <time_scale>': "
                          "k_c >= 0, c_p > 0, T0 > 0, time_scale > 0");
      iarg += 6;
    } else if (strcmp(arg[iarg], "minerals") == 0 && iarg + 1 < narg) {
      read_minerals(arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "chain") == 0 && iarg + 2 < narg) {
      read_chain(arg[iarg + 1], arg[iarg + 2]);
      iarg += 3;
    } else if (strcmp(arg[iarg], "bodies") == 0 && iarg + 1 < narg) {
      const int g = group->find(arg[iarg + 1]);
      if (g < 0) error->all(FLERR, "fix heat/friction: 'bodies <group>': no such group");
      bodybit_ = group->bitmask[g];
      iarg += 2;
    } else if (strcmp(arg[iarg], "melt_at") == 0 && iarg + 2 < narg) {
      melting_ = true;
      t_melt_ = atof(arg[iarg + 1]);
      latent_ = atof(arg[iarg + 2]);
      if (!(t_melt_ > 0.0) || !(latent_ >= 0.0))
        error->all(FLERR, "fix heat/friction: 'melt_at <T_m K> <L J/kg>': T_m > 0, L >= 0");
      iarg += 3;
    } else {
      static char msg[320];   // static: LIGGGHTS prints it again at exit
      snprintf(msg, sizeof msg, "fix heat/friction: unknown keyword '%s'; allowed: 'heat coulomb|all', "
               "'tol <value>', 'melt_type <type>', 'wall <group> every <N>', "
               "'conduct <group> <k_c> <c_p> <T0> <time_scale>', 'chain <group> <file>', 'minerals <file>', 'melt_at <T_m> <L>', 'bodies <group>' (the friction coefficients "
               "are the pair style's tables)", arg[iarg]);
      error->all(FLERR, msg);
    }
  }
  if (!(tol_ >= 0.0 && tol_ < 1.0)) error->all(FLERR, "fix heat/friction: 'tol' must be in [0, 1)");
  if (melting_ && !conduct_) error->all(FLERR, "fix heat/friction: 'melt_at' needs 'conduct' (its group, c_p, T0)");
  if (!chains_.empty() && !conduct_) error->all(FLERR, "fix heat/friction: 'chain' needs 'conduct'");
  if (!minerals_.empty() && !conduct_) error->all(FLERR, "fix heat/friction: 'minerals' needs 'conduct'");
  if (bodybit_ && !conduct_) error->all(FLERR, "fix heat/friction: 'bodies' needs 'conduct'");
  if (bodybit_ && !minerals_.empty())
    error->all(FLERR, "fix heat/friction: 'bodies' does not take 'minerals' (a body's spheres are one grain "
                      "of one mineral; the minerals file assigns them atom by atom)");
  if (bodybit_ && !atom->molecule_flag) error->all(FLERR, "fix heat/friction: 'bodies' needs molecule ids");
  if (!chains_.empty()) restart_global = 1;     // the chains' temperatures
  if (melting_ && !(t_melt_ > t0_)) error->all(FLERR, "fix heat/friction: 'melt_at': T_m must exceed the conduction's T0");
  slide_lo_ = (1.0 - tol_) * (1.0 - tol_);
  slide_hi_ = (1.0 + tol_) * (1.0 + tol_);
  roll_lo_ = (1.0 - 1e-6) * (1.0 - 1e-6);
  roll_hi_ = (1.0 + 1e-6) * (1.0 + 1e-6);
  if (!atom->radius_flag || !atom->omega_flag)
    error->all(FLERR, "fix heat/friction needs atom_style granular");
  if (force->pair_match("gran", 0) == NULL) error->all(FLERR, "fix heat/friction needs pair_style gran");
  scalar_flag = 1;
  vector_flag = 1;
  size_vector = 13;
  comm_forward = 3;
  nevery = 1;
  global_freq = 1;
  extscalar = 1;
  extvector = -1;
  memory->create(extlist, size_vector, "heat/friction:extlist");
  for (int k = 0; k < size_vector; k++) extlist[k] = (k < 7 || k >= 10) ? 1 : 0;
}

FixHeatFriction::~FixHeatFriction() {
  memory->destroy(mu_);
  memory->destroy(mu_r_);
  memory->destroy(v0_);
  memory->destroy(dv_);
  memory->destroy(acc_);
  memory->destroy(accx_);
  memory->destroy(rare_mark_);
  memory->destroy(pairs_);
  memory->destroy(loads_);
  memory->destroy(temp_);
  memory->destroy(links_);
  memory->destroy(kmax_);
  memory->destroy(mineral_);
  memory->destroy(extlist);
}

void FixHeatFriction::grow_contacts() {
  capacity_ = capacity_ > 0 ? 2 * capacity_ : 4 * atom->nmax + 64;
  memory->grow(pairs_, 2 * capacity_, "heat/friction:pairs");
  memory->grow(loads_, LOAD * capacity_, "heat/friction:loads");
}

void FixHeatFriction::record(int i, int j, const double *Fi, const double *en, double Ti, double Tj,
                             double fel, double fn) {
  if (ncontacts_ == capacity_) grow_contacts();
  int *p = pairs_ + 2 * ncontacts_;
  double *l = loads_ + LOAD * ncontacts_;
  ncontacts_++;
  p[0] = i;
  p[1] = j;
  l[0] = Fi[0];
  l[1] = Fi[1];
  l[2] = en[0];
  l[3] = en[1];
  l[4] = Ti;
  l[5] = Tj;
  l[6] = fel;
  l[7] = fn - fel;
}

// The fix's per-atom scalar property <name> (cumulative, kept in restart files, not
// communicated): found, or made (zero) if the deck has not defined it.
FixPropertyAtom *FixHeatFriction::property(const char *name, bool create) {
  FixPropertyAtom *f = static_cast<FixPropertyAtom *>(
      modify->find_fix_property(name, "property/atom", "scalar", 0, 0, style, !create));
  if (f == NULL && create) {
    const char *fixarg[9] = {name, "all", "property/atom", name, "scalar", "yes", "no", "no", "0."};
    f = modify->add_fix_property_atom(9, const_cast<char **>(fixarg), style);
  }
  return f;
}

void FixHeatFriction::post_create() {
  fix_q_ = property("frictionHeat", true);
  if (conduct_) fix_c_ = property("conductedHeat", true);
  if (melting_) fix_f_ = property("meltFraction", true);
  if (!minerals_.empty()) fix_m_ = property("mineral", true);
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
    static char msg[512];   // static: LIGGGHTS prints it again at exit
    snprintf(msg, sizeof msg,
             "fix heat/friction: pair_style gran's contact model (hash %lld) is not one the "
             "project compiles with the heat hook; allowed: %s",
             (long long)pair->hashcode(), gouge::heat_variants_description());
    error->all(FLERR, msg);
  }
  fix_q_ = property("frictionHeat", false);
  melt_ = static_cast<FixMeltCluster *>(modify->find_fix_style_strict("melt/cluster", 0));
  if (conduct_ && melt_ != NULL && !melt_->thermal())
    error->all(FLERR, "fix heat/friction: 'conduct' in a melt run needs fix melt/cluster's 'thermal' (the melt "
                      "spheres must carry their grain's true mass: their heat capacity is rmass c_p)");
  if (conduct_) {
    fix_c_ = property("conductedHeat", false);
    if (!atom->rmass_flag) error->all(FLERR, "fix heat/friction: 'conduct' needs per-atom masses (rmass)");
  }
  if (melting_) fix_f_ = property("meltFraction", false);
  if (!minerals_.empty()) fix_m_ = property("mineral", false);
  records_ = melt_ != NULL && melt_type_ > 0;
  // the atoms whose force sums the hook must keep itself (see forcedbit_): the groups of
  // every other fix that can change f or torque between the pair and end_of_step, or before
  // the pair (enforce2d only zeroes f_z and torque x, y, which are not read); a rigid-body fix
  // whatever its mask
  forcedbit_ = 0;
  for (int k = 0; k < modify->nfix; k++) {
    Fix *fx = modify->fix[k];
    if (fx == this || strcmp(fx->style, "enforce2d") == 0) continue;
    const int acts = FixConst::PRE_FORCE | FixConst::POST_FORCE | FixConst::PRE_FINAL_INTEGRATE;
    if ((modify->fmask[k] & acts) || strncmp(fx->style, "rigid", 5) == 0) forcedbit_ |= fx->groupbit;
  }
  // GOUGE_HEAT_KEEP_SUMS set: the hook keeps every atom's sums (the path before atom->f was
  // read), for the test that both paths give the same run to the last digit
  if (getenv("GOUGE_HEAT_KEEP_SUMS") != NULL) forcedbit_ = ~0;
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

// 'bodies': each body's mass (its atoms' sum over the ranks), indexed by molecule id
void FixHeatFriction::setup_bodies() {
  const int *mol = atom->molecule;
  int local = 0;
  for (int i = 0; i < atom->nlocal; i++)
    if ((atom->mask[i] & bodybit_) && mol[i] > local) local = mol[i];
  MPI_Allreduce(&local, &maxmol_, 1, MPI_INT, MPI_MAX, world);
  body_heat_.assign(maxmol_ + 1, 0.0);
  body_heat_all_.assign(maxmol_ + 1, 0.0);
  for (int i = 0; i < atom->nlocal; i++)
    if (atom->mask[i] & bodybit_) body_heat_[mol[i]] += atom->rmass[i];
  body_mass_.assign(maxmol_ + 1, 0.0);
  MPI_Allreduce(body_heat_.data(), body_mass_.data(), maxmol_ + 1, MPI_DOUBLE, MPI_SUM, world);
}

// 'bodies': every body one thermal node: its heat (created and conducted) shared by mass,
// the created heat left where it was made, the conducted part set to make up the share
void FixHeatFriction::share_body_heat() {
  const int *mol = atom->molecule;
  const double *rmass = atom->rmass;
  sum_body_heat();
  for (int i = 0; i < nlocal_; i++)
    if (mask_[i] & bodybit_) c_[i] = rmass[i] / body_mass_[mol[i]] * body_heat_all_[mol[i]] - q_[i];
}

// 'bodies' with 'melt_at': each body's melt fraction from its heat (created and conducted,
// summed over its spheres and the ranks) and its mass, set on every sphere of it
void FixHeatFriction::body_melt_fraction(double *f) {
  const int *mol = atom->molecule;
  sum_body_heat();
  for (int i = 0; i < nlocal_; i++)
    if (mask_[i] & bodybit_) f[i] = melt_share(body_heat_all_[mol[i]], body_mass_[mol[i]], cp_, t_melt_, latent_);
}

// 'bodies': each body's heat (created and conducted), summed over its atoms and the ranks,
// into body_heat_all_ (by molecule id)
void FixHeatFriction::sum_body_heat() {
  const int *mol = atom->molecule;
  for (int m = 0; m <= maxmol_; m++) body_heat_[m] = 0.0;
  for (int i = 0; i < nlocal_; i++)
    if (mask_[i] & bodybit_) body_heat_[mol[i]] += q_[i] + c_[i];
  MPI_Allreduce(body_heat_.data(), body_heat_all_.data(), maxmol_ + 1, MPI_DOUBLE, MPI_SUM, world);
}

// the share of its latent heat a mass m has taken with the heat h (enthalpy method), in [0, 1]
double FixHeatFriction::melt_share(double h, double m, double cp, double tm, double lat) const {
  const double h1 = m * cp * (tm - t0_);
  const double x = lat > 0.0 ? (h - h1) / (m * lat) : (h >= h1 ? 1.0 : 0.0);
  return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x);
}

void FixHeatFriction::setup(int) {
  if (bodybit_) setup_bodies();
  // no heat at setup: the forces of step 0 have not moved anything yet (and the pair
  // style does not call contact() then: shearupdate is off).  A run starts its wall window
  // afresh (like fix ave/time).
  for (int k = 0; k < 4; k++) wall_sum_[k] = 0.0;
  melt_scanned_ = false;               // (types may have been set between the runs)
  // each atom's mineral from the file, the first time (a resumed run has them already)
  if (fix_m_ && !mineral_of_.empty()) {
    double *mk = fix_m_->vector_atom;
    for (size_t n = 0; n < mineral_of_.size(); n++) {
      const int i = atom->map(mineral_of_[n].first);
      if (i >= 0 && i < atom->nlocal && mk[i] == 0.0) mk[i] = mineral_of_[n].second;
    }
    mineral_of_.clear();
  }
}

// Before the pair style: the velocities it will see, per-atom sums set to zero.
void FixHeatFriction::pre_force(int) {
  nlocal_ = atom->nlocal;
  if (atom->nmax > nmax_) {
    nmax_ = atom->nmax;
    memory->destroy(v0_);
    memory->destroy(dv_);
    memory->destroy(acc_);
    memory->destroy(accx_);
    memory->destroy(rare_mark_);
    memory->create(v0_, 3 * nmax_, "heat/friction:v0");
    memory->create(dv_, 3 * nmax_, "heat/friction:dv");
    memory->create(acc_, ACC * nmax_, "heat/friction:acc");
    memory->create(accx_, ACCX * nmax_, "heat/friction:accx");
    memory->create(rare_mark_, nmax_, "heat/friction:rare");
    memset(rare_mark_, 0, nmax_);
    rare_.reserve(nmax_);
    // zero once: end_of_step sets every row it reads back to zero for the next step
    memset(acc_, 0, sizeof(double) * ACC * nmax_);
    memset(accx_, 0, sizeof(double) * ACCX * nmax_);
  }
  dt_ = update->dt;
  groupbit_ = groupbit;
  mask_ = atom->mask;
  type_ = atom->type;
  dash_ = melt_ ? melt_->dashpot_dv() : NULL;
  q_ = fix_q_->vector_atom;
  // the options of this step's contacts (contact_t): melt if there are dashpots or melt
  // contacts, or any atom of melt_type here (local or ghost: give() sends such a contact's
  // heat to its melt side)
  bool melt = dash_ != NULL || records_;
  if (!melt && melt_type_ > 0) {
    // the atoms here (local and ghost) change only when the neighbour lists are rebuilt, and
    // without fix melt/cluster (records_) nothing in a run changes an atom's type: looked
    // for again only then (and at a run's set-up)
    if (neighbor->ago == 0 || !melt_scanned_) {
      const int nall = atom->nlocal + atom->nghost;
      bool any = false;
      for (int i = 0; i < nall && !any; i++) any = type_[i] == melt_type_;
      melt_here_ = any;
      melt_scanned_ = true;
    }
    melt = melt_here_;
  }
  mode_ = (all_ ? 1 : 0) | (rolling_ ? 2 : 0) | (conduct_ ? 4 : 0) | (melt ? 8 : 0);
  fsum_ = !melt;
  double **v = atom->v, **omega = atom->omega;
  for (int i = 0; i < nlocal_; i++) {
    double *s = v0_ + 3 * i;
    s[0] = v[i][0];
    s[1] = v[i][1];
    s[2] = omega[i][2];
  }
  n_sliding_step_ = 0.0;
  ncontacts_ = 0;
  if (conduct_) {
    if (atom->nmax > tmax_) {
      tmax_ = atom->nmax;
      memory->destroy(temp_);
      memory->destroy(links_);
      memory->destroy(kmax_);
      memory->destroy(mineral_);
      memory->create(temp_, tmax_, "heat/friction:temp");
      memory->create(links_, tmax_, "heat/friction:links");
      if (fix_m_) {
        memory->create(kmax_, tmax_, "heat/friction:kmax");
        memory->create(mineral_, tmax_, "heat/friction:mineral");
      }
    }
    kdt_ = k_c_ * dt_ * tscale_;
    c_ = fix_c_->vector_atom;
    const double *rmass = atom->rmass;
    if (fix_m_) {
      const double *mk = fix_m_->vector_atom;
      for (int i = 0; i < nlocal_; i++) {
        mineral_[i] = mk[i];
        kmax_[i] = 0.0;
      }
    }
    if (bodybit_) share_body_heat();
    for (int i = 0; i < nlocal_; i++) {
      temp_[i] = (mask_[i] & cbit_) ? temperature(q_[i] + c_[i], rmass[i], mineral_ ? (int)mineral_[i] : 0)
                                    : wall_temperature(mask_[i]);
      links_[i] = 0;
    }
    comm_mode_ = 1;                      // the ghosts' temperatures, from their owners
    comm->forward_comm_fix(this);
    comm_mode_ = 0;
  }
}

// After the second half kick: the work the contacts did during the kick, exactly.  With
// d = v(n+1) - v(n+1/2) (and likewise for omega) of an atom, the forces and torques of its
// contacts did (F.d + T.dw) dt more work on it than at v(n+1/2), their normal springs stored
// f_el e_n.d dt more, their damping did f_d e_n.d dt more (F, T, f_el e_n, f_d e_n: the
// sums over its contacts of what acts on it: acc_, accx_ or atom->f, torque).  The atom's heat gets its own side of
// the difference, stored less work, so every term is known on the atom's rank.  The
// contacts with a melt sphere (records_) are taken one by one instead, their heat to the
// melt side, with the ghost atoms' d from their owners.
void FixHeatFriction::end_of_step() {
  double **v = atom->v, **omega = atom->omega;
  double **f = atom->f, **torque = atom->torque;
  const double dt = update->dt;
  double work = 0.0, stored = 0.0, damp = 0.0, slide = 0.0, roll = 0.0;
  double kwork = 0.0, kstored = 0.0, kdamp = 0.0;
  double pw = 0.0, fx = 0.0, fy = 0.0;
  // d is kept (dv_) only for the melt contacts' loop below, which needs the ghosts' too
  const bool keep_d = records_ && melt_->cluster_count() > 0;
  for (int i = 0; i < nlocal_; i++) {
    const double *s = v0_ + 3 * i;
    double d[3];
    d[0] = v[i][0] - s[0];
    d[1] = v[i][1] - s[1];
    d[2] = omega[i][2] - s[2];
    if (keep_d)
      for (int c = 0; c < 3; c++) dv_[3 * i + c] = d[c];
    double *a = acc_ + ACC * i, *x = accx_ + ACCX * i;
    // the contact force and torque sums: atom->f's and atom->torque's, unless the hook kept them
    const bool own = fsum_ && !(mask_[i] & forcedbit_);
    const double a0 = own ? f[i][0] : x[0], a1 = own ? f[i][1] : x[1], a2 = own ? torque[i][2] : x[2];
    const double kick = a0 * d[0] + a1 * d[1] + a2 * d[2];
    const double st = a[0] * d[0] + a[1] * d[1];
    // totals at full-step velocities straight from the sums (per-atom-path contacts)
    work += a0 * v[i][0] + a1 * v[i][1] + a2 * omega[i][2];
    stored += a[0] * v[i][0] + a[1] * v[i][1];
    damp += a[2] * v[i][0] + a[3] * v[i][1];
    if (all_ && (mask_[i] & groupbit_)) q_[i] += (st - kick) * dt;
    if (mask_[i] & wallbit_) {
      pw -= a0 * v[i][0] + a1 * v[i][1];
      fx += a0;
      fy += a1;
    }
    for (int k = 0; k < ACC; k++) a[k] = 0.0;
    if (!own)
      for (int k = 0; k < 3; k++) x[k] = 0.0;
  }
  // the Coulomb and rolling terms of the atoms that have some, in the order of their indices
  // (the sums and heats of a loop over every atom, whose other terms are zero)
  std::sort(rare_.begin(), rare_.end());
  for (size_t n = 0; n < rare_.size(); n++) {
    const int i = rare_[n];
    const double *s = v0_ + 3 * i;
    const double d[3] = {v[i][0] - s[0], v[i][1] - s[1], omega[i][2] - s[2]};   // (as above)
    double *x = accx_ + ACCX * i;
    const double sl = x[3] * d[0] + x[4] * d[1] + x[5] * d[2];
    const double ro = x[6] * d[2];
    slide += sl;
    roll += ro;
    if (!all_ && (mask_[i] & groupbit_)) q_[i] += (sl + ro) * dt;
    for (int k = 3; k < ACCX; k++) x[k] = 0.0;
    rare_mark_[i] = 0;
  }
  rare_.clear();
  // (no cluster yet, on any rank, in a run melting on the fly: no melt contact to take)
  if (keep_d) {
    comm->forward_comm_fix(this);
    for (int c = 0; c < ncontacts_; c++) {
      const int i = pairs_[2 * c], j = pairs_[2 * c + 1];
      const double *l = loads_ + LOAD * c;
      const double *di = dv_ + 3 * i, *dj = dv_ + 3 * j;
      const double dd0 = di[0] - dj[0], dd1 = di[1] - dj[1];
      const double kick = l[0] * dd0 + l[1] * dd1 + l[4] * di[2] + l[5] * dj[2];
      const double dn = l[2] * dd0 + l[3] * dd1;
      const bool both = j < nlocal_;
      const double share = both ? 1.0 : 0.5;
      // the kick's change of the terms the contact counted at v(n+1/2)
      kwork += share * kick;
      kstored += share * l[6] * dn;
      kdamp += share * l[7] * dn;
      if (all_) give<true>(i, j, 0.5 * (l[6] * dn - kick) * dt);
      w_melt_local_ += share * (l[6] * dn - kick) * dt;
      if (mask_[i] & wallbit_) {
        pw -= l[0] * v[i][0] + l[1] * v[i][1];
        fx += l[0];
        fy += l[1];
      }
      if (both && (mask_[j] & wallbit_)) {
        pw += l[0] * v[j][0] + l[1] * v[j][1];
        fx -= l[0];
        fy -= l[1];
      }
    }
  }
  if (melting_) {
    // the share of its latent heat each atom has taken, after this step's heat and conduction
    // ('bodies': each body's, from its heat and mass, the same for all its spheres: a body
    // melts whole)
    const double *rmass = atom->rmass;
    double *f = fix_f_->vector_atom;
    if (bodybit_) body_melt_fraction(f);
    for (int i = 0; i < nlocal_; i++)
      if ((mask_[i] & cbit_) && !(mask_[i] & bodybit_)) {
        const Mineral *mn = mineral_ ? mineral_at((int)mineral_[i]) : NULL;
        f[i] = melt_share(q_[i] + c_[i], rmass[i], mn ? mn->cp : cp_, mn ? mn->t_melt : t_melt_,
                          mn ? mn->latent : latent_);
      }
  }
  if (conduct_) {
    // the discrete maximum principle of this step's explicit update: every atom's new
    // temperature a convex combination of the old ones (sum of k_c dt s over its contacts <= m c_p)
    const double *rmass = atom->rmass;
    double worst = 0.0;
    for (int i = 0; i < nlocal_; i++)
      if ((mask_[i] & cbit_) && links_[i] > 0) {
        const Mineral *mn = mineral_ ? mineral_at((int)mineral_[i]) : NULL;
        const double r = (mineral_ ? kmax_[i] : links_[i] * kdt_) / (rmass[i] * (mn ? mn->cp : cp_));
        if (r > worst) worst = r;
      }
    double all = 0.0;                    // one reduction per step, conduction runs only
    MPI_Allreduce(&worst, &all, 1, MPI_DOUBLE, MPI_MAX, world);
    if (all > 1.0) {
      static char msg[320];             // LIGGGHTS keeps the pointer to print it again at exit
      snprintf(msg, sizeof msg, "fix heat/friction: conduct: step %ld: an atom's contacts move %.3g times its "
               "heat capacity per step (k_c dt time_scale x contacts / (m c_p) must be <= 1, the explicit "
               "update's maximum principle): lower the time step or time_scale", (long)update->ntimestep, all);
      error->all(FLERR, msg);
    }
  }
  if (!chains_.empty()) advance_chains();
  w_contact_local_ -= (work + kwork) * dt;
  w_damp_local_ -= (damp + kdamp) * dt;
  w_all_local_ += (stored - work + kstored - kwork) * dt;
  w_slide_local_ += slide * dt;
  w_roll_local_ += roll * dt;
  n_sliding_local_ = n_sliding_step_;
  if (wall_every_) {
    wall_sum_[0] += pw;
    wall_sum_[1] += fx;
    wall_sum_[2] += fy;
    wall_sum_[3] += 1.0;
    if (update->ntimestep % wall_every_ == 0) {
      double all[3];
      MPI_Allreduce(wall_sum_, all, 3, MPI_DOUBLE, MPI_SUM, world);
      for (int k = 0; k < 3; k++) wall_mean_[k] = all[k] / wall_sum_[3];
      for (int k = 0; k < 4; k++) wall_sum_[k] = 0.0;
    }
  }
}

void FixHeatFriction::repair_rigid_ghost_masses() {
  PairGran *pair = static_cast<PairGran *>(force->pair_match("gran", 0));
  if (pair == NULL || pair->fr_pair() == NULL || neighbor->ago != 0 || pair->mr_pair() == NULL) return;
  rigid_mass_ = pair->mr_pair();
  comm_mode_ = 2;
  comm->forward_comm_fix(this);
  comm_mode_ = 0;
  rigid_mass_ = NULL;
}

int FixHeatFriction::pack_comm(int n, int *list, double *buf, int, int *) {
  int m = 0;
  if (comm_mode_ == 2) {
    for (int k = 0; k < n; k++) buf[m++] = rigid_mass_[list[k]];
    return 1;
  }
  if (comm_mode_ == 1) {
    for (int k = 0; k < n; k++) {
      buf[m++] = temp_[list[k]];
      if (mineral_) buf[m++] = mineral_[list[k]];
    }
    return mineral_ ? 2 : 1;
  }
  for (int k = 0; k < n; k++) {
    const double *d = dv_ + 3 * list[k];
    for (int c = 0; c < 3; c++) buf[m++] = d[c];
  }
  return 3;   // LIGGGHTS' Comm (LAMMPS of 2013) takes the datums per atom, not the total
}

void FixHeatFriction::unpack_comm(int n, int first, double *buf) {
  int m = 0;
  if (comm_mode_ == 2) {
    for (int i = first; i < first + n; i++) rigid_mass_[i] = buf[m++];
    return;
  }
  if (comm_mode_ == 1) {
    for (int i = first; i < first + n; i++) {
      temp_[i] = buf[m++];
      if (mineral_) mineral_[i] = buf[m++];
    }
    return;
  }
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
  if (n == 11 || n == 12) {                 // the same on every rank
    double total = 0.0;
    for (size_t c = 0; c < chains_.size(); c++) total += n == 11 ? chains_[c].q_in : chains_[c].q_far;
    return total;
  }
  if (n == 10) {
    double all = 0.0;
    MPI_Allreduce(&to_walls_local_, &all, 1, MPI_DOUBLE, MPI_SUM, world);
    return all;
  }
  if (n >= 7) return wall_mean_[n - 7];   // reduced when its window closed
  const double values[7] = {w_slide_local_, w_contact_local_, n_sliding_local_, w_roll_local_,
                            w_damp_local_, w_all_local_, w_melt_local_};
  double local = values[n];
  double all = 0.0;
  MPI_Allreduce(&local, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixHeatFriction::memory_usage() {
  return (6.0 + ACC + ACCX) * sizeof(double) * nmax_ + (sizeof(char) + sizeof(int)) * (double)nmax_ +
         (2.0 * sizeof(int) + LOAD * sizeof(double)) * capacity_;
}

// A chain file (workflow/stages/shear.py, from fem.coupled.chain_operators):
//     gouge-melt chain 1
//     nodes <n>
//     t_far <K>
//     <capacity J/K> <conductance to the next node W/K>     (n lines; the last: to the far boundary)
void FixHeatFriction::read_chain(const char *group_name, const char *path) {
  static char msg[512];   // static: LIGGGHTS prints it again at exit
  const int g = group->find(group_name);
  if (g < 0) {
    snprintf(msg, sizeof msg, "fix heat/friction: 'chain %s %s': no such group", group_name, path);
    error->all(FLERR, msg);
  }
  FILE *fp = fopen(path, "r");
  if (fp == NULL) {
    snprintf(msg, sizeof msg, "fix heat/friction: 'chain': cannot open '%s'", path);
    error->all(FLERR, msg);
  }
  Chain ch;
  ch.bit = group->bitmask[g];
  int version = 0, n = 0;
  bool ok = fscanf(fp, " gouge-melt chain %d nodes %d t_far %lf", &version, &n, &ch.t_far) == 3 && version == 1 && n > 0;
  for (int i = 0; ok && i < n; i++) {
    double c = 0.0, k = 0.0;
    ok = fscanf(fp, "%lf %lf", &c, &k) == 2 && c > 0.0 && k > 0.0;
    ch.cap.push_back(c);
    ch.g.push_back(k);
  }
  fclose(fp);
  if (!ok) {
    snprintf(msg, sizeof msg, "fix heat/friction: 'chain': '%s' is not a chain file of version 1 ('gouge-melt "
             "chain 1', 'nodes <n>', 't_far <K>', then n lines '<capacity > 0> <conductance > 0>')", path);
    error->all(FLERR, msg);
  }
  ch.T.assign(n, ch.t_far);
  ch.q_step = ch.q_in = ch.q_far = 0.0;
  chains_.push_back(ch);
}

// Every chain one backward-Euler step over dt time_scale, with the heat its wall's contacts
// conducted this step (summed over the ranks) into its surface node: the tridiagonal system
// (C / dt + K) T' = C / dt T + q / dt + g_far t_far, by the Thomas algorithm.  Its sum is the
// exact balance: sum C (T' - T) = q - g_far (T'_last - t_far) dt.
void FixHeatFriction::advance_chains() {
  const int nc = chains_.size();
  std::vector<double> local(nc), sum(nc);
  for (int c = 0; c < nc; c++) local[c] = chains_[c].q_step;
  MPI_Allreduce(&local[0], &sum[0], nc, MPI_DOUBLE, MPI_SUM, world);
  const double h = update->dt * tscale_;
  for (int c = 0; c < nc; c++) {
    Chain &ch = chains_[c];
    ch.q_step = 0.0;
    const int n = ch.T.size();
    std::vector<double> cp(n), dp(n);
    for (int i = 0; i < n; i++) {
      const double gl = i > 0 ? ch.g[i - 1] : 0.0;
      const double a = -gl, b = ch.cap[i] / h + gl + ch.g[i], cu = i < n - 1 ? -ch.g[i] : 0.0;
      double r = ch.cap[i] / h * ch.T[i];
      if (i == 0) r += sum[c] / h;
      if (i == n - 1) r += ch.g[i] * ch.t_far;
      const double den = i > 0 ? b - a * cp[i - 1] : b;
      cp[i] = cu / den;
      dp[i] = i > 0 ? (r - a * dp[i - 1]) / den : r / den;
    }
    ch.T[n - 1] = dp[n - 1];
    for (int i = n - 2; i >= 0; i--) ch.T[i] = dp[i] - cp[i] * ch.T[i + 1];
    ch.q_in += sum[c];
    ch.q_far += ch.g[n - 1] * (ch.T[n - 1] - ch.t_far) * h;
  }
}

// The chains' temperatures and totals in the restart file (only with 'chain').
void FixHeatFriction::write_restart(FILE *fp) {
  if (comm->me != 0) return;
  std::vector<double> list;
  list.push_back(chains_.size());
  for (size_t c = 0; c < chains_.size(); c++) {
    list.push_back(chains_[c].T.size());
    list.push_back(chains_[c].q_in);
    list.push_back(chains_[c].q_far);
    list.insert(list.end(), chains_[c].T.begin(), chains_[c].T.end());
  }
  int size = list.size() * sizeof(double);
  fwrite(&size, sizeof(int), 1, fp);
  fwrite(&list[0], sizeof(double), list.size(), fp);
}

void FixHeatFriction::restart(char *buf) {
  const double *list = reinterpret_cast<double *>(buf);
  size_t p = 0;
  const size_t nc = (size_t)list[p++];
  if (nc != chains_.size())
    error->all(FLERR, "fix heat/friction: the restart file's chains are not this run's ('chain' keywords)");
  for (size_t c = 0; c < nc; c++) {
    const size_t n = (size_t)list[p++];
    if (n != chains_[c].T.size())
      error->all(FLERR, "fix heat/friction: a chain of the restart file has another number of nodes");
    chains_[c].q_in = list[p++];
    chains_[c].q_far = list[p++];
    for (size_t i = 0; i < n; i++) chains_[c].T[i] = list[p++];
  }
}

// A minerals file (workflow/stages/shear.py, coupling/minerals.py):
//     gouge-melt minerals 1
//     minerals <n>
//     <T_m K> <L J/kg> <c_p J/kg/K> <conductance factor>      (n lines; mineral k is line k, 1-based)
//     atoms <N>
//     <atom id> <mineral>                                      (N lines)
void FixHeatFriction::read_minerals(const char *path) {
  static char msg[512];   // static: LIGGGHTS prints it again at exit
  FILE *fp = fopen(path, "r");
  if (fp == NULL) {
    snprintf(msg, sizeof msg, "fix heat/friction: 'minerals': cannot open '%s'", path);
    error->all(FLERR, msg);
  }
  int version = 0, n = 0, na = 0;
  bool ok = fscanf(fp, " gouge-melt minerals %d minerals %d", &version, &n) == 2 && version == 1 && n > 0;
  for (int k = 0; ok && k < n; k++) {
    Mineral mn;
    ok = fscanf(fp, "%lf %lf %lf %lf", &mn.t_melt, &mn.latent, &mn.cp, &mn.kfac) == 4 && mn.t_melt > 0.0 &&
         mn.latent >= 0.0 && mn.cp > 0.0 && mn.kfac > 0.0;
    minerals_.push_back(mn);
  }
  ok = ok && fscanf(fp, " atoms %d", &na) == 1 && na >= 0;
  for (int a = 0; ok && a < na; a++) {
    int id = 0, k = 0;
    ok = fscanf(fp, "%d %d", &id, &k) == 2 && id > 0 && k >= 1 && k <= n;
    mineral_of_.push_back(std::make_pair(id, k));
  }
  fclose(fp);
  if (!ok) {
    snprintf(msg, sizeof msg, "fix heat/friction: 'minerals': '%s' is not a minerals file of version 1 "
             "('gouge-melt minerals 1', 'minerals <n>', n lines '<T_m> <L> <c_p> <factor>', 'atoms <N>', "
             "N lines '<atom id> <mineral 1..n>')", path);
    error->all(FLERR, msg);
  }
}
