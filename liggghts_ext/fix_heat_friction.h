/* gouge-melt: frictional heat of the contacts, accumulated inside the DEM run.
   SPEC Eq. 1: a contact at the Coulomb limit dissipates mu |F_n| |v_slip| dt in a step,
   half of it into each of its two atoms; with the epsd2 rolling resistance (the
   angularity proxy), a contact at its rolling limit dissipates |M_r| |w_rel| dt, also
   shared half and half.  Optionally ("heat all") every dissipation of the contact model
   is the heat.

   The contacts are read where the pair style computes them: the project's compiled
   pair gran variants (pair_gran_heat.cpp) hand each contact's forces to contact() below,
   once per contact and step, with no second pass, no stored contact list and no extra
   communication.  GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(heat/friction,FixHeatFriction)
#else
#ifndef GOUGE_FIX_HEAT_FRICTION_H
#define GOUGE_FIX_HEAT_FRICTION_H

#include <cmath>

#include "contact_interface.h"
#include <vector>

#include "fix.h"

namespace LAMMPS_NS {

class FixHeatFriction : public Fix {
 public:
  FixHeatFriction(class LAMMPS *, int, char **);
  ~FixHeatFriction();
  void post_create();
  int setmask();
  void init();
  void setup(int);
  void pre_force(int);
  void end_of_step();
  double compute_scalar();
  double compute_vector(int);
  double memory_usage();
  // Under fix rigid (clumps), pair gran takes each atom's body mass for the contacts' effective
  // mass, local atoms from fix rigid and ghosts by a forward communication that LIGGGHTS 3.8
  // truncates to an int (PairGran::unpack_comm): a ghost of a body under 1 kg gets 0 and the
  // pair falls back on its sphere's mass, so a contact across a periodic or processor
  // boundary has another damping on each side (restitution 0.56 for 0.5, momentum not kept).
  // Called by the project's pair variants at the start of each pass of a reneighbouring step
  // (after PairGran::compute filled the masses): sends the owners' values to the ghosts whole.
  void repair_rigid_ghost_masses();
  int pack_comm(int, int *, double *, int, int *);
  void unpack_comm(int, int, double *);

  // One contact of the pair style, after its forces are final (sd, fi, fj as LIGGGHTS'
  // Granular<> loop holds them; velocities are those the pair sees, v(n+1/2)).
  inline __attribute__((always_inline)) void contact(const LIGGGHTS::ContactModels::SurfacesIntersectData &sd,
                      const LIGGGHTS::ContactModels::ForceData &fi,
                      const LIGGGHTS::ContactModels::ForceData &fj);
  // contact() for one combination of the run's options, fixed for the step in pre_force
  // (mode_): heat all, rolling resistance, conduction, melt (dashpots, melt contacts, or any
  // atom of melt_type): the branches of the others compiled out, the arithmetic the same
  template <bool ALL, bool ROLL, bool COND, bool MELT>
  inline __attribute__((always_inline)) void contact_t(const LIGGGHTS::ContactModels::SurfacesIntersectData &sd,
                        const LIGGGHTS::ContactModels::ForceData &fi,
                        const LIGGGHTS::ContactModels::ForceData &fj);

  // For fix melt/cluster: whether heat is conducted, the temperatures of this step (local
  // and ghost atoms, valid from this fix's pre_force to the next exchange) and the
  // temperature of an atom of mass m holding heat h (created + conducted).
  bool conducts() const { return conduct_; }
  void write_restart(FILE *);
  void restart(char *);
  const double *temperatures() const { return temp_; }
  double temperature_of(double h, double m, int mineral = 0) const { return temperature(h, m, mineral); }
  // the per-atom mineral (1-based index into the 'minerals' table, 0: the fix's own values)
  class FixPropertyAtom *mineral_property() const { return fix_m_; }

 private:
  // The runs are 2D (dimension 2, enforce2d): positions, velocities, forces and contact
  // normals in the plane, spins and torques along z, so every sum below keeps only its
  // in-plane terms (the z terms of the 3D expressions are exactly zero: the same results
  // bit for bit, with records of 8 doubles instead of 14).
  // the pair style's coefficients per type pair (its property/global tables), flat
  // (ntypes + 1)^2 arrays indexed [type_i * stride + type_j]: Coulomb, rolling (epsd2; all 0
  // for the variant without rolling resistance)
  int stride_;
  double *mu_;
  double *mu_r_;
  bool rolling_;
  int *type_;
  class FixMeltCluster *melt_;     // the melt clusters, or NULL
  const double *dash_;             // their dashpots' velocity change this step (2 per atom)
  double tol_;       // relative tolerance of |F_t| = mu |F_n|
  bool all_;         // heat = every dissipation of the contact model (else Eq. 1 + rolling)
  class FixPropertyAtom *fix_q_;   // per-atom heat received (J), "frictionHeat"
  // per step (set in pre_force)
  double dt_;
  int nlocal_;
  int groupbit_;
  double *q_;
  int *mask_;
  // per local atom, this step: v (x, y) and omega z the pair sees (3)
  int nmax_;
  double *v0_;
  double *dv_;        // v(n+1) - v(n+1/2) and likewise omega (3; kept in steps with melt contacts, ghosts too)
  // Per local atom, the sums over this step's contacts of what the second half kick's work
  // needs (forces and torques on the atom): F (x, y), T z, the elastic normal force
  // f_el e_n (x, y), the normal damping force (x, y), the Coulomb limit times the slip
  // direction (x, y) and its torque arm (the derivative of the slip speed by the atom's
  // spin), the rolling limit times the sign of the relative spin.  Each atom's own side
  // of a contact is added where the atom is local, so no ghost values are needed.
  // Two arrays: acc_ the normal forces, which every contact adds to (4 doubles an atom:
  // f_el e_n, the damping normal force), and accx_ the rest (7: F, T z, the Coulomb and
  // rolling terms), which only sliding or rolling contacts and the atoms of forcedbit_ add
  // to; so the pair loop's per-atom traffic is one half cache line.
  static const int ACC = 4, ACCX = 7;
  double *acc_, *accx_;
  // the local atoms whose Coulomb and rolling terms (accx_ 3..6) a sliding or rolling
  // contact wrote to this step (0.16 % of dry_H45's contact-steps), each once (rare_mark_):
  // end_of_step reads and clears only their terms, in the order of their indices
  std::vector<int> rare_;
  char *rare_mark_;
  inline void mark_rare(int i) {
    if (!rare_mark_[i]) {
      rare_mark_[i] = 1;
      rare_.push_back(i);
    }
  }
  // Melt runs (fix melt/cluster exists): a contact with a melt sphere gives all its heat
  // to the melt side (give()), so its kick term is taken per contact: its two atoms and
  // F_i (x, y), e_n (x, y), T_i z, T_j z, elastic and damping normal forces, with the
  // ghost atoms' velocity changes sent by their owners (one forward communication).
  static const int LOAD = 8;
  bool records_;
  int *pairs_;
  double *loads_;
  int ncontacts_, capacity_;
  void grow_contacts();
  void record(int i, int j, const double *Fi, const double *en, double Ti, double Tj, double fel,
              double fn);
  // the upper wall: its group, the mean power its contacts give the grains and the mean
  // force on it over each window of wall_every_ steps (summed locally, reduced once a window)
  int wallbit_;
  int wall_every_;
  double wall_sum_[4];             // this window, this rank: -F.v, F x, F y, steps
  double wall_mean_[3];            // the last complete window, all ranks
  // a contact's heat to its two atoms, half and half (j only if this rank owns it); with a
  // melt sphere on one side only, all of it to the melt sphere (SPEC 6: a molten grain's
  // heat is every dissipation of its cluster and its contacts; a solid grain's stays the
  // frictional work of its contacts with solids)
  // (inlined into contact(): it reuses the types the contact has read)
  int mode_;                       // contact_t's options this step: 1 all, 2 rolling, 4 conduct, 8 melt
  // atoms whose force and torque can hold more than this step's pair contacts when
  // end_of_step reads them: the groups of the other fixes that act on forces (init()).  In a
  // step without melt, the hook sums the contact forces and torques only for these atoms;
  // for the others, end_of_step takes atom->f and atom->torque, which hold exactly those sums
  // (the same additions in the same order: pair gran's force_update, relax 1)
  int forcedbit_;
  bool fsum_;                      // this step: the others' force sums are atom->f's
  template <bool MELT>
  inline __attribute__((always_inline)) void give(int i, int j, double half) {
    double hi = half, hj = half;
    if (MELT && melt_type_) {
      const bool mi = type_[i] == melt_type_, mj = type_[j] == melt_type_;
      if (mi != mj) {
        hi = mi ? 2.0 * half : 0.0;
        hj = 2.0 * half - hi;
      }
    }
    if (mask_[i] & groupbit_) q_[i] += hi;
    if (j < nlocal_ && (mask_[j] & groupbit_)) q_[j] += hj;
  }
  double slide_lo_, slide_hi_;     // (1 -+ tol)^2
  double roll_lo_, roll_hi_;       // (1 -+ 1e-6)^2
  double w_slide_local_;           // heat created on this rank since the start (J)
  double w_roll_local_;            // plastic work of the rolling resistance (J)
  double w_contact_local_;         // energy the contact forces took from this rank's atoms (J)
  double n_sliding_local_;         // sliding contact-sides seen in the last step
  double n_sliding_step_;
  double w_damp_local_;            // dissipation of the normal damping (J)
  double w_all_local_;             // every dissipation of the contacts (J)
  int melt_type_;                  // atom type of the melt spheres (0: none)
  bool melt_here_, melt_scanned_;  // an atom of melt_type_ among this rank's local and ghost atoms
  double w_melt_local_;            // the part of w_all at contacts with a melt sphere (J)
  // Conduction (keyword 'conduct <group> <k_c> <c_p> <T0> <time_scale>', SPEC Eq. 2 inside the run):
  // each contact and step moves k_c (T_j - T_i) dt s into atom i (s = time_scale: a run at
  // V_DEM standing for V conducts over s = V_DEM / V times the step).  T = T0 + (heat created
  // + heat conducted) / (m c_p) for the atoms of <group>; an atom outside it (a wall sphere)
  // stays at T0 and the heat it takes is counted in to_walls.  Explicit: each rank adds its
  // own atoms' sides, the ghosts' temperatures come from their owners (one forward
  // communication per step); end_of_step refuses a step whose update of an atom would not
  // be a convex combination of temperatures (sum over its contacts of k_c dt s > m c_p: the
  // discrete maximum principle).
  bool conduct_;
  double k_c_, cp_, t0_, tscale_, kdt_;
  class FixPropertyAtom *fix_c_;   // per-atom heat received by conduction (J), "conductedHeat"
  double *c_;
  double *temp_;                   // T of local and ghost atoms this step
  int *links_;                     // contacts of each local atom this step
  double *kmax_;                   // with minerals: the sum of its contacts' k_c dt s
  int tmax_;
  int comm_mode_;                  // what pack_comm sends: 0 = dv (melt runs), 1 = temperature,
                                   // 2 = pair gran's rigid-body masses (repair_rigid_ghost_masses)
  double *rigid_mass_;             // pair gran's per-atom rigid-body masses, while mode 2 sends them
  // 'bodies <group>': the group's atoms of one molecule id are one thermal node (a clump):
  // before each step's temperatures, their heat is shared by mass (one sum over the ranks);
  // with 'melt_at', one melt fraction per body, from its heat and mass (a second sum)
  int bodybit_;
  int maxmol_;
  std::vector<double> body_mass_, body_heat_, body_heat_all_;
  void share_body_heat();
  void body_melt_fraction(double *f);
  void sum_body_heat();
  double melt_share(double h, double m, double cp, double tm, double lat) const;
  void setup_bodies();

  double to_walls_local_;          // heat conducted into atoms outside the group (J)
  int cbit_;                       // the conduction group's bit
  class FixPropertyAtom *property(const char *name, bool create);
  // The wall rock as the second pass's 1D chain (keyword 'chain <group> <file>', with
  // 'conduct'; one per wall): the atoms of <group> take the temperature of the chain's
  // surface node, and the heat their contacts conduct goes into it; the chain (capacities,
  // conductances, last node tied to the far boundary at t_far) advances by backward Euler
  // over dt time_scale every step, the same on every rank after one sum of the heat it got.
  struct Chain {
    int bit;
    std::vector<double> cap, g, T;   // per node: capacity (J/K), conductance to the next (W/K), temperature
    double t_far, q_step, q_in, q_far;   // this step's heat in (this rank), totals in and to the far boundary
  };
  std::vector<Chain> chains_;
  void read_chain(const char *group, const char *path);
  void advance_chains();
  inline double wall_temperature(int mask) const {
    for (size_t c = 0; c < chains_.size(); c++)
      if (mask & chains_[c].bit) return chains_[c].T[0];
    return t0_;
  }
  inline void to_wall(int mask, double q) {
    to_walls_local_ += q;
    for (size_t c = 0; c < chains_.size(); c++)
      if (mask & chains_[c].bit) chains_[c].q_step += q;
  }
  // Melting by the enthalpy method (keyword 'melt_at <T_m K> <L J/kg>', with 'conduct'): an
  // atom of the conduction group whose heat H (created + conducted) reaches m c_p (T_m - T0)
  // holds at T_m while it takes m L more, then heats again (the liquid's c_p taken as the
  // solid's); per-atom meltFraction = the share of m L taken, 0 .. 1.
  bool melting_;
  double t_melt_, latent_;
  class FixPropertyAtom *fix_f_;   // "meltFraction"
  // Minerals (keyword 'minerals <file>', with 'conduct'): per atom a mineral of a table (its
  // melting point, latent heat, c_p and a conductance factor); the file also gives each
  // grain's mineral by atom id; per-atom property "mineral" (1-based; 0: the fix's own
  // T_m, L, c_p).  A contact conducts k_c times the harmonic mean of its two factors.
  struct Mineral { double t_melt, latent, cp, kfac; };
  std::vector<Mineral> minerals_;
  std::vector<std::pair<int, int> > mineral_of_;   // (atom id, 1-based mineral) from the file
  class FixPropertyAtom *fix_m_;   // "mineral", or NULL
  double *mineral_;                // its values this step, local and ghost (NULL without 'minerals')
  void read_minerals(const char *path);
  inline const Mineral *mineral_at(int k) const { return k > 0 ? &minerals_[k - 1] : NULL; }
  inline __attribute__((always_inline)) double temperature(double h, double m, int k = 0) const {
    const Mineral *mn = mineral_at(k);
    const double c = m * (mn ? mn->cp : cp_);
    if (!melting_) return t0_ + h / c;
    const double tm = mn ? mn->t_melt : t_melt_;
    const double h1 = c * (tm - t0_);
    if (h <= h1) return t0_ + h / c;
    const double h2 = h1 + m * (mn ? mn->latent : latent_);
    return h <= h2 ? tm : tm + (h - h2) / c;
  }
  inline __attribute__((always_inline)) void conduct(int i, int j) {
    double kdt = kdt_;
    if (mineral_) {
      const Mineral *a = mineral_at((int)mineral_[i]), *b = mineral_at((int)mineral_[j]);
      const double fa = a ? a->kfac : 1.0, fb = b ? b->kfac : 1.0;
      kdt *= 2.0 * fa * fb / (fa + fb);
    }
    const double qc = kdt * (temp_[j] - temp_[i]);     // into i
    const bool gi = mask_[i] & cbit_, gj = mask_[j] & cbit_;
    if (gi) {
      c_[i] += qc;
      links_[i]++;
      if (mineral_) kmax_[i] += kdt;
      if (!gj) to_wall(mask_[j], -qc);
    }
    if (j < nlocal_ && gj) {
      c_[j] -= qc;
      links_[j]++;
      if (mineral_) kmax_[j] += kdt;
      if (!gi) to_wall(mask_[i], qc);
    }
  }
  bool melt_contact(int i, int j) const {
    return melt_type_ && (type_[i] == melt_type_ || type_[j] == melt_type_);
  }
};

inline __attribute__((always_inline)) void FixHeatFriction::contact(const LIGGGHTS::ContactModels::SurfacesIntersectData &sd,
                                     const LIGGGHTS::ContactModels::ForceData &fi,
                                     const LIGGGHTS::ContactModels::ForceData &fj) {
  switch (mode_) {
#define GOUGE_MODE(m) case m: contact_t<(m & 1) != 0, (m & 2) != 0, (m & 4) != 0, (m & 8) != 0>(sd, fi, fj); return;
    GOUGE_MODE(0) GOUGE_MODE(1) GOUGE_MODE(2) GOUGE_MODE(3) GOUGE_MODE(4) GOUGE_MODE(5) GOUGE_MODE(6) GOUGE_MODE(7)
    GOUGE_MODE(8) GOUGE_MODE(9) GOUGE_MODE(10) GOUGE_MODE(11) GOUGE_MODE(12) GOUGE_MODE(13) GOUGE_MODE(14)
    GOUGE_MODE(15)
#undef GOUGE_MODE
  }
}

// Work of one contact over the step, at the velocities the pair sees; end_of_step() adds
// what the step's second half kick changes (exactly: see the .cpp).  Costs matter here:
// this runs for every contact of every step, inside the pair loop.
template <bool ALL, bool ROLL, bool COND, bool MELT>
inline __attribute__((always_inline)) void FixHeatFriction::contact_t(const LIGGGHTS::ContactModels::SurfacesIntersectData &sd,
                                     const LIGGGHTS::ContactModels::ForceData &fi,
                                     const LIGGGHTS::ContactModels::ForceData &fj) {
  // Every input is read into a local first and every store comes last: a store through a
  // double pointer could alias any of them, and the compiler would read them all again.
  const int i = sd.i, j = sd.j;
  const int pair = sd.itype * stride_ + sd.jtype;     // (the pair's type[i], type[j])
  const double dt = dt_;
  const double en0 = sd.en[0], en1 = sd.en[1];
  const double vi0 = sd.v_i[0], vi1 = sd.v_i[1], vj0 = sd.v_j[0], vj1 = sd.v_j[1];
  const double wi = sd.omega_i[2], wj = sd.omega_j[2];
  const double F0 = fi.delta_F[0], F1 = fi.delta_F[1];
  const double Ti = fi.delta_torque[2], Tj = fj.delta_torque[2];
  const double vn = sd.vn, cri = sd.cri, crj = sd.crj;
  const double fel = sd.kn * sd.deltan;
  const double fn = F0 * en0 + F1 * en1;
  const double wi_work = (F0 * vi0 + F1 * vi1 + Ti * wi) * dt;
  const double wj_work = (Tj * wj - F0 * vj0 - F1 * vj1) * dt;
  const bool both = j < nlocal_;
  const double share = both ? 1.0 : 0.5;
  double vn_store = vn;
  if (MELT && dash_) {
    const double *di = dash_ + 2 * i, *dj = dash_ + 2 * j;
    vn_store -= 0.5 * ((di[0] - dj[0]) * en0 + (di[1] - dj[1]) * en1);
  }
  const double dissipated = -(wi_work + wj_work) + fel * vn_store * dt;
  const double ft0 = F0 - fn * en0, ft1 = F1 - fn * en1;
  // rolling resistance at its limit: heat rlimit |w_i - w_j| dt at v(n+1/2); the kick adds
  // rlimit sign(w_i - w_j) (dw_i - dw_j) dt (exact in 2D unless the relative spin reverses
  // within the kick)
  double roll_half = 0.0, roll_g = 0.0;
  if (ROLL) {
    const double mur = mu_r_[pair];
    if (mur > 0.0) {
      // |M_r| against mu_r R* |F_n|, R* = r_i r_j / (r_i + r_j), without a division per contact
      const double mr = Ti + cri * (en0 * ft1 - en1 * ft0);
      const double rsum = sd.radi + sd.radj;
      const double lim_rsum = mur * sd.radi * sd.radj * fabs(fn);   // rlimit (r_i + r_j)
      const double mr2 = mr * mr * rsum * rsum, l2 = lim_rsum * lim_rsum;
      if (l2 > 0.0 && mr2 >= roll_lo_ * l2 && mr2 <= roll_hi_ * l2) {
        const double rlimit = lim_rsum / rsum;
        const double wr = wi - wj;
        roll_half = 0.5 * rlimit * fabs(wr) * dt;
        roll_g = wr > 0.0 ? rlimit : (wr < 0.0 ? -rlimit : 0.0);
      }
    }
  }
  // Coulomb limit: heat limit |v_t| dt at v(n+1/2), v_t the tangential part of the surfaces'
  // relative velocity (v_i - v_j - (cri w_i + crj w_j) z x e_n); the kick adds limit t.dv_t dt
  // with t = v_t / |v_t| (in 2D exact unless the slip reverses within the kick)
  double slide_half = 0.0, s0 = 0.0, s1 = 0.0, sg = 0.0;
  bool sliding = false;
  const double limit = mu_[pair] * fabs(fn);
  const double ft2 = ft0 * ft0 + ft1 * ft1;
  if (limit > 0.0 && ft2 >= slide_lo_ * limit * limit && ft2 <= slide_hi_ * limit * limit) {
    sliding = true;
    const double vt1 = sd.vtr1, vt2 = sd.vtr2;
    const double rn = vt1 * en0 + vt2 * en1;
    const double t0 = vt1 - rn * en0, t1 = vt2 - rn * en1;
    const double speed = sqrt(t0 * t0 + t1 * t1);
    slide_half = 0.5 * limit * speed * dt;
    if (speed > 0.0) {
      s0 = limit * t0 / speed;
      s1 = limit * t1 / speed;
      sg = en0 * s1 - en1 * s0;   // limit t.(z x e_n)
    }
  }
  // stores
  if (sliding) {
    w_slide_local_ += 2.0 * share * slide_half;
    n_sliding_step_ += share;
  }
  if (roll_half > 0.0) w_roll_local_ += 2.0 * share * roll_half;
  const bool melt_c = MELT && records_ && melt_contact(i, j);
  if (melt_c) {
    // the totals of a melt contact from its own terms (the others' come from the per-atom
    // sums in end_of_step)
    w_contact_local_ -= both ? wi_work + wj_work : wi_work;
    w_damp_local_ -= share * (fn - fel) * vn * dt;
    w_all_local_ += share * dissipated;
    w_melt_local_ += share * dissipated;
    record(i, j, fi.delta_F, sd.en, Ti, Tj, fel, fn);
  } else {
    const double fd = fn - fel;
    double *ai = acc_ + ACC * i;
    if (MELT || (mask_[i] & forcedbit_)) {
      double *xi = accx_ + ACCX * i;
      xi[0] += F0;
      xi[1] += F1;
      xi[2] += Ti;
    }
    ai[0] += fel * en0;
    ai[1] += fel * en1;
    ai[2] += fd * en0;
    ai[3] += fd * en1;
    if (both) {
      double *aj = acc_ + ACC * j;
      if (MELT || (mask_[j] & forcedbit_)) {
        double *xj = accx_ + ACCX * j;
        xj[0] -= F0;
        xj[1] -= F1;
        xj[2] += Tj;
      }
      aj[0] -= fel * en0;
      aj[1] -= fel * en1;
      aj[2] -= fd * en0;
      aj[3] -= fd * en1;
    }
  }
  if (sliding || roll_g != 0.0) {
    double *xi = accx_ + ACCX * i;
    mark_rare(i);
    xi[3] += s0;
    xi[4] += s1;
    xi[5] -= cri * sg;
    xi[6] += roll_g;
    if (both) {
      double *xj = accx_ + ACCX * j;
      mark_rare(j);
      xj[3] -= s0;
      xj[4] -= s1;
      xj[5] -= crj * sg;
      xj[6] -= roll_g;
    }
  }
  if (ALL || sliding || roll_half > 0.0) give<MELT>(i, j, ALL ? 0.5 * dissipated : slide_half + roll_half);
  if (COND) conduct(i, j);
}

}  // namespace LAMMPS_NS
#endif
#endif
