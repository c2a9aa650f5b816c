/* gouge-melt: fix balance/slabs, dynamic load balance of a run split in slabs along x
   ("processors * 1 1").

   LIGGGHTS 3.8 has no balance command, but its Comm keeps non-uniform sub-domains
   (Comm::uniform = 0, Comm::xsplit) and its Verlet resets the sub-domains, the ghost
   exchange pattern and the bins at every reneighbouring when a fix says that it changes
   them (Fix::box_change_domain).  This fix, at each run's set-up and at the first
   reneighbouring at least N steps after its last check (it forces none), weighs each local
   atom by 1 + its number of pair neighbours, sums the weights along x over all
   ranks in a fine histogram and, when the most loaded rank holds more than a threshold
   times the mean, moves the slabs' cuts so that each holds an equal share.  A cut moves at
   most to its neighbours' old cuts (an atom then changes rank by one slab at most, which
   Comm::exchange carries) and no slab gets narrower than the ghost cut-off.  A melting run
   needs it: the clusters' spheres, about 24 per molten grain, gather where the gouge melts,
   so equal slabs of the box hold unequal work.

   Syntax: fix ID all balance/slabs every N threshold T [type_weight <atom type> <extra weight>]
   (type_weight: the work a pair count does not see, e.g. the bonds of a melt cluster's
   spheres, whose pairs inside their cluster are excluded)
   Output: compute_vector, [0] the imbalance (max over mean of the ranks' weights) measured
   at the last check, [1] the number of rebalances done.  GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(balance/slabs,FixBalanceSlabs)
#else
#ifndef GOUGE_FIX_BALANCE_SLABS_H
#define GOUGE_FIX_BALANCE_SLABS_H

#include <vector>

#include "fix.h"

namespace LAMMPS_NS {

class FixBalanceSlabs : public Fix {
 public:
  FixBalanceSlabs(class LAMMPS *, int, char **);
  int setmask();
  void init();
  void setup_pre_exchange();
  void pre_exchange();
  double compute_vector(int);

  // The cuts (fractions of the box length, interior ones, in order) that share the
  // cumulative weight `cum` (cum[b]: the weight of bins 0..b-1, nb + 1 values) equally
  // among `p` slabs, each cut kept within its neighbours' `old` cuts and slabs at least
  // `wmin` (fraction) wide.  Returns false if no such cuts exist.
  static bool share_cuts(const std::vector<double> &cum, int p, const double *old, double wmin,
                         std::vector<double> &cuts);

 private:
  int every_;
  double threshold_;
  double imbalance_;
  int rebalances_;
  bigint next_;                   // the first step of the next check
  bool comm_ready_;               // Comm::setup has run (its cutghost is set)
  int extra_type_;                // type_weight: atoms of this type (0: none) weigh more
  double extra_weight_;
  void rebalance();
};

}

#endif
#endif
