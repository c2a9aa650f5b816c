/* gouge-melt: frictional heat of sliding contacts, accumulated inside the DEM run.
   SPEC Eq. 1: a contact at the Coulomb limit dissipates mu |F_n| |v_slip| dt in a step,
   half of it into each of its two atoms; with the epsd2 rolling resistance (the
   angularity proxy), a contact at its rolling limit dissipates |M_r| |w_rel| dt, also
   shared half and half.  Optionally ("heat all") every dissipation of the contact model
   is the heat.  GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(heat/friction,FixHeatFriction)
#else
#ifndef GOUGE_FIX_HEAT_FRICTION_H
#define GOUGE_FIX_HEAT_FRICTION_H

#include "fix.h"

namespace LAMMPS_NS {

class FixHeatFriction : public Fix {
 public:
  FixHeatFriction(class LAMMPS *, int, char **);
  void post_create();
  int setmask();
  void init();
  void setup(int);
  void end_of_step();
  int pack_comm(int, int *, double *, int, int *);
  void unpack_comm(int, int, double *);
  double compute_scalar();
  double compute_vector(int);

 private:
  double mu_;        // Coulomb coefficient of the pair style (all type pairs)
  double mu_r_;      // epsd2 rolling-resistance coefficient (0: no rolling model)
  double tol_;       // relative tolerance of |F_t| = mu |F_n|
  double ystar_;     // Hertz effective modulus E / (2 (1 - nu^2)); 0 if not given
  bool all_;         // heat = every dissipation of the contact model (else Eq. 1 + rolling)
  class PairGran *pair_;
  class FixPropertyAtom *fix_q_;   // per-atom heat received (J), "frictionHeat"
  double w_slide_local_;           // heat created on this rank since the start (J)
  double w_roll_local_;            // plastic work of the rolling resistance (J)
  double w_contact_local_;         // work of all contact forces on this rank's atoms (J)
  double n_sliding_local_;         // sliding contact-sides seen in the last step
  double w_damp_local_;            // dissipation of the normal damping (J)
  double w_all_local_;             // every dissipation of the contacts (J)
};

}  // namespace LAMMPS_NS
#endif
#endif
