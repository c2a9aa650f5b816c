/* gouge-melt: fix balance/slabs (see fix_balance_slabs.h).  GPL-2.0-or-later. */
#include "fix_balance_slabs.h"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mpi.h>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "neighbor.h"
#include "neigh_list.h"
#include "pair.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {
const int NBINS_PER_SLAB = 200;   // histogram resolution: a cut lands within 1/200 of a slab
}

FixBalanceSlabs::FixBalanceSlabs(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), every_(0), threshold_(0.0), imbalance_(1.0), rebalances_(0), next_(0), comm_ready_(false),
      extra_type_(0), extra_weight_(0.0) {
  if ((narg != 7 && narg != 10) || strcmp(arg[3], "every") != 0 || strcmp(arg[5], "threshold") != 0 ||
      (narg == 10 && strcmp(arg[7], "type_weight") != 0))
    error->all(FLERR, "fix balance/slabs: syntax is 'fix ID all balance/slabs every N threshold T "
                      "[type_weight <atom type> <extra weight>]'");
  every_ = atoi(arg[4]);
  threshold_ = atof(arg[6]);
  if (narg == 10) {
    extra_type_ = atoi(arg[8]);
    extra_weight_ = atof(arg[9]);
    if (extra_type_ < 1 || extra_type_ > atom->ntypes || !(extra_weight_ >= 0.0))
      error->all(FLERR, "fix balance/slabs: type_weight needs an atom type of the run and a weight >= 0");
  }
  if (every_ <= 0) error->all(FLERR, "fix balance/slabs: 'every' must be a positive number of steps");
  if (!(threshold_ >= 1.0)) error->all(FLERR, "fix balance/slabs: 'threshold' must be at least 1 (max / mean load)");
  if (comm->procgrid[1] != 1 || comm->procgrid[2] != 1)
    error->all(FLERR, "fix balance/slabs: the ranks must be split along x only (processors * 1 1)");
  box_change_domain = 1;          // Verlet then resets sub-domains, exchange pattern and bins
  vector_flag = 1;
  size_vector = 2;
  global_freq = 1;
  extvector = 0;
}

int FixBalanceSlabs::setmask() { return PRE_EXCHANGE; }

void FixBalanceSlabs::init() { next_ = update->ntimestep + every_; }

// At each run's start: the sub-domains at once (a resumed run starts from equal slabs)
void FixBalanceSlabs::setup_pre_exchange() { rebalance(); }

// at the first reneighbouring (the atoms' own: none is forced) at least N steps after the last
void FixBalanceSlabs::pre_exchange() {
  if (update->ntimestep < next_) return;
  next_ = update->ntimestep + every_;
  comm_ready_ = true;
  rebalance();
}

bool FixBalanceSlabs::share_cuts(const std::vector<double> &cum, int p, const double *old, double wmin,
                                 std::vector<double> &cuts) {
  const int nb = static_cast<int>(cum.size()) - 1;
  const double total = cum[nb];
  cuts.assign(p + 1, 0.0);
  cuts[p] = 1.0;
  if (!(total > 0.0)) return false;
  int b = 0;
  for (int k = 1; k < p; k++) {
    const double t = total * k / p;
    while (b < nb - 1 && cum[b + 1] < t) b++;
    const double in = cum[b + 1] > cum[b] ? (t - cum[b]) / (cum[b + 1] - cum[b]) : 0.5;
    double f = (b + (in < 0.0 ? 0.0 : in > 1.0 ? 1.0 : in)) / nb;
    if (f < old[k - 1]) f = old[k - 1];
    if (f > old[k + 1]) f = old[k + 1];
    cuts[k] = f;
  }
  for (int k = 1; k < p; k++)
    if (cuts[k] < cuts[k - 1] + wmin) cuts[k] = cuts[k - 1] + wmin;
  for (int k = p - 1; k > 0; k--)
    if (cuts[k] > cuts[k + 1] - wmin) cuts[k] = cuts[k + 1] - wmin;
  for (int k = 1; k <= p; k++)
    if (cuts[k] - cuts[k - 1] < wmin * (1.0 - 1e-12)) return false;
  for (int k = 1; k < p; k++)
    if (cuts[k] < old[k - 1] || cuts[k] > old[k + 1]) return false;
  return true;
}

void FixBalanceSlabs::rebalance() {
  const int p = comm->procgrid[0];
  if (p == 1) return;
  const int nlocal = atom->nlocal, nb = NBINS_PER_SLAB * p;
  double **x = atom->x;
  const double lo = domain->boxlo[0], prd = domain->xprd;
  // weights: 1 + the atom's pair neighbours, when the list is this atom set's (the list of
  // a run's first set-up is not built yet: atoms count alone), + type_weight's extra
  std::vector<double> w(nlocal, 1.0);
  NeighList *list = force->pair ? force->pair->list : NULL;
  if (list && list->inum == nlocal)
    for (int ii = 0; ii < list->inum; ii++) w[list->ilist[ii]] += list->numneigh[list->ilist[ii]];
  if (extra_type_ > 0)
    for (int i = 0; i < nlocal; i++)
      if (atom->type[i] == extra_type_) w[i] += extra_weight_;
  std::vector<double> h(nb, 0.0), all(nb, 0.0);
  double mine = 0.0;
  for (int i = 0; i < nlocal; i++) {
    double f = (x[i][0] - lo) / prd;
    f -= floor(f);
    int b = static_cast<int>(f * nb);
    if (b >= nb) b = nb - 1;
    h[b] += w[i];
    mine += w[i];
  }
  MPI_Allreduce(&h[0], &all[0], nb, MPI_DOUBLE, MPI_SUM, world);
  double mx = 0.0, sum = 0.0;
  MPI_Allreduce(&mine, &mx, 1, MPI_DOUBLE, MPI_MAX, world);
  MPI_Allreduce(&mine, &sum, 1, MPI_DOUBLE, MPI_SUM, world);
  imbalance_ = sum > 0.0 ? mx * p / sum : 1.0;
  if (imbalance_ <= threshold_) return;
  std::vector<double> cum(nb + 1, 0.0), cuts;
  for (int b = 0; b < nb; b++) cum[b + 1] = cum[b] + all[b];
  // no slab narrower than the ghost cut-off: the user's and the neighbour lists', and the one
  // the last Comm::setup found (none yet at the first run's set-up)
  double cut = neighbor->cutneighmax > comm->cutghostuser ? neighbor->cutneighmax : comm->cutghostuser;
  if (comm_ready_ && comm->cutghost[0] > cut) cut = comm->cutghost[0];
  const double wmin = cut / prd;
  if (!share_cuts(cum, p, comm->xsplit, wmin, cuts)) return;
  comm->uniform = 0;
  for (int k = 1; k < p; k++) comm->xsplit[k] = cuts[k];
  rebalances_++;
}

double FixBalanceSlabs::compute_vector(int n) { return n == 0 ? imbalance_ : rebalances_; }
