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
  int pack_comm(int, int *, double *, int, int *);
  void unpack_comm(int, int, double *);

  // One contact of the pair style, after its forces are final (sd, fi, fj as LIGGGHTS'
  // Granular<> loop holds them; velocities are those the pair sees, v(n+1/2)).
  inline void contact(const LIGGGHTS::ContactModels::SurfacesIntersectData &sd,
                      const LIGGGHTS::ContactModels::ForceData &fi,
                      const LIGGGHTS::ContactModels::ForceData &fj);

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
  double *dv_;        // v(n+1) - v(n+1/2) and likewise omega, local and ghost atoms (3)
  // this step's contacts, for the work of their forces during the second half kick:
  // atoms i, j and F_i (x, y), e_n (x, y), T_i z, T_j z, elastic and damping normal forces
  static const int LOAD = 8;
  int *pairs_;
  double *loads_;
  int ncontacts_, capacity_;
  void grow_contacts();
  // this step's contacts at the Coulomb limit (record, limit, v_t (3), cri, crj) and at the
  // rolling limit (record, limit, w_i - w_j (3)), all at v(n+1/2)
  static const int SLIDE = 6, ROLL = 3;
  double *slides_, *rolls_;
  int nslide_, slide_cap_, nroll_, roll_cap_;
  void grow_limits(double *&list, int &cap, int width, const char *name);
  double limit_heat(int c, double limit, double *rel, double dt);
  // a contact's heat to its two atoms, half and half (j only if this rank owns it); with a
  // melt sphere on one side only, all of it to the melt sphere (SPEC 6: a molten grain's
  // heat is every dissipation of its cluster and its contacts; a solid grain's stays the
  // frictional work of its contacts with solids)
  void give(int i, int j, double half) {
    double hi = half, hj = half;
    if (melt_type_) {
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
  double w_melt_local_;            // the part of w_all at contacts with a melt sphere (J)
  bool melt_contact(int i, int j) const {
    return melt_type_ && (type_[i] == melt_type_ || type_[j] == melt_type_);
  }
};

// Work of one contact over the step, at the velocities the pair sees; end_of_step() adds
// what the step's second half kick changes (exactly: see the .cpp).  Costs matter here:
// this runs for every contact of every step, inside the pair loop.
inline void FixHeatFriction::contact(const LIGGGHTS::ContactModels::SurfacesIntersectData &sd,
                                     const LIGGGHTS::ContactModels::ForceData &fi,
                                     const LIGGGHTS::ContactModels::ForceData &fj) {
  const int i = sd.i, j = sd.j;
  const int pair = type_[i] * stride_ + type_[j];
  const double dt = dt_;
  const double *en = sd.en;
  const double *vi = sd.v_i, *vj = sd.v_j;
  const double wi = sd.omega_i[2], wj = sd.omega_j[2];
  const double *Fi = fi.delta_F;
  const double Ti = fi.delta_torque[2], Tj = fj.delta_torque[2];
  const double fn = Fi[0] * en[0] + Fi[1] * en[1];
  const double vn = sd.vn;
  const double wi_work = (Fi[0] * vi[0] + Fi[1] * vi[1] + Ti * wi) * dt;
  const double wj_work = (Tj * wj - Fi[0] * vj[0] - Fi[1] * vj[1]) * dt;
  const bool both = j < nlocal_;
  const double share = both ? 1.0 : 0.5;
  w_contact_local_ -= both ? wi_work + wj_work : wi_work;
  const double fel = sd.kn * sd.deltan;
  double vn_store = vn;
  if (dash_) {
    const double *di = dash_ + 2 * i, *dj = dash_ + 2 * j;
    vn_store -= 0.5 * ((di[0] - dj[0]) * en[0] + (di[1] - dj[1]) * en[1]);
  }
  const double dissipated = -(wi_work + wj_work) + fel * vn_store * dt;
  w_damp_local_ -= share * (fn - fel) * vn * dt;
  w_all_local_ += share * dissipated;
  if (melt_contact(i, j)) w_melt_local_ += share * dissipated;
  const double ft[2] = {Fi[0] - fn * en[0], Fi[1] - fn * en[1]};
  if (rolling_ && mu_r_[pair] > 0.0) {
    const double mr = Ti + sd.cri * (en[0] * ft[1] - en[1] * ft[0]);
    const double rlimit = mu_r_[pair] * sd.radi * sd.radj / (sd.radi + sd.radj) * fabs(fn);
    if (rlimit > 0.0 && mr * mr >= roll_lo_ * rlimit * rlimit && mr * mr <= roll_hi_ * rlimit * rlimit) {
      if (nroll_ == roll_cap_) grow_limits(rolls_, roll_cap_, ROLL, "heat/friction:rolls");
      double *r = rolls_ + ROLL * nroll_++;
      r[0] = ncontacts_;
      r[1] = rlimit;
      r[2] = wi - wj;
    }
  }
  const double limit = mu_[pair] * fabs(fn);
  const double ft2 = ft[0] * ft[0] + ft[1] * ft[1];
  if (limit > 0.0 && ft2 >= slide_lo_ * limit * limit && ft2 <= slide_hi_ * limit * limit) {
    if (nslide_ == slide_cap_) grow_limits(slides_, slide_cap_, SLIDE, "heat/friction:slides");
    double *r = slides_ + SLIDE * nslide_++;
    r[0] = ncontacts_;
    r[1] = limit;
    r[2] = sd.vtr1;
    r[3] = sd.vtr2;
    r[4] = sd.cri;
    r[5] = sd.crj;
    n_sliding_step_ += share;
  }
  if (all_) give(i, j, 0.5 * dissipated);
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

}  // namespace LAMMPS_NS
#endif
#endif
