/* gouge-melt: fix melt/cluster (see fix_melt_cluster.h).

   Syntax:  fix ID group melt/cluster file <topology file> [thermal] [convert <solid type> <melt type>
            <melt group> <spacing> <sphere radius> <k> <c> <kappa> every <N> [clumps <fix rigid/clumps id>
            <group>]] [vft <A> <B> <C> <eta_ref> every <N>]
   (convert: pre_exchange below; with clumps: convert_clumps)

   The topology file (written by coupling/melt.py) lists, per cluster, its grain id, its
   member atoms (tags; the first is the cluster's anchor), its bonds (two member indices,
   rest length r0 (m), spring k (N/m), dashpot c (N s/m)) and its triangles (three member
   indices counter-clockwise, rest area A0 (m^2), area stiffness kappa (N/m)):

       melt/cluster topology 1
       clusters <N>
       cluster <grain id> <members> <bonds> <triangles>
       <tag> ...
       <a> <b> <r0> <k> <c>            (one line per bond)
       <a> <b> <c> <A0> <kappa>        (one line per triangle)

   Forces (post_force): bond spring F_a = -k (r - r0) e_ab, e_ab = (x_a - x_b) / r, and per
   triangle the energy kappa (A - A0)^2 / (2 A0), A the signed area: with kappa = K_A t the
   area term adds K_A to the 2D bulk modulus of a lattice under uniform dilation.  All
   forces are central or in-plane: no torque, nothing out of the plane (fix enforce2d may
   run before or after).  The springs' and area terms' energy changed over the drift with
   the velocities before this step's dashpot update; velocity Verlet's kinetic energy pairs
   their forces with the full-step velocities instead, which differ by half the update dv:
   each sphere's -F.dv dt / 2 goes with the dashpots' heat (to the sphere and to [1]), so
   that the energy balance closes to second order in dt.

   Dashpots (pre_force): integrated exactly, pair by pair, in the splitting of Shardlow
   (2003), as LAMMPS' fix shardlow does for DPD: for each bond in turn, the relative
   velocity along the bond u decays as du/dt = -c u / mu (mu = m_a m_b / (m_a + m_b)), so
   u -> u exp(-c dt / mu), with equal and opposite impulses along e_ab.  Each update keeps
   momentum and angular momentum, is stable at any time step, and removes exactly
   mu (u^2 - u'^2) / 2 of kinetic energy: that is the dashpot's heat, half to each sphere
   (the per-atom frictionHeat of fix heat/friction, J).  A sweep is the bonds in the file's
   order over dt/2, then in the reverse order over dt/2 (symmetric).

   Where in the step: pre_force runs after the drift and the communication, before the
   pair style.  The dashpot update sits between the two half kicks, so the velocity at the
   force evaluation of each step is still the mean of the two half-step velocities around
   it, and fix heat/friction's work of the contact forces at full-step velocities stays
   exact (define this fix before heat/friction: its pre_force must come first).  The drift
   before it used the velocities before the update, so heat/friction takes the elastic
   energy a contact stores with the dashpots' velocity change of this step halved out
   (dashpot_dv(): the change, local and ghost atoms).

   Parallel: a cluster is handled by the rank owning its anchor; its other members are
   local atoms or ghosts there (a cluster is smaller than the ghost cut-off), taken as the
   image closest to the anchor.  What the cluster gives its ghost members (velocity
   changes and heat in pre_force, forces in post_force) goes to their owners by one
   reverse communication; the new velocities then go to every ghost by one forward
   communication.  Each atom belongs to one cluster and each cluster to one rank, so the
   result does not depend on the number of ranks (to the rounding of the sums).

   Outputs: global vector [1] heat of the dashpots since the start (J; with the split term
   of post_force), [2] elastic energy
   of the bond springs now (J), [3] energy of the area terms now (J). */
#include "fix_melt_cluster.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "atom_vec.h"
#include "fix_heat_friction.h"
#include "fix_rigid_clumps.h"
#include "fix_property_atom.h"
#include "fix_property_global.h"
#include "force.h"
#include "group.h"
#include "memory.h"
#include "modify.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

inline void FixMeltCluster::min_image(double &dx, double &dy) const {
  if (domain->xperiodic && fabs(dx) > domain->xprd_half) dx += dx < 0.0 ? domain->xprd : -domain->xprd;
  if (domain->yperiodic && fabs(dy) > domain->yprd_half) dy += dy < 0.0 ? domain->yprd : -domain->yprd;
}

FixMeltCluster::FixMeltCluster(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), max_members_(0), thermal_(false), fix_c_(NULL), heat_(NULL), convert_(false),
      solid_type_(0), melt_type_(0), melt_bit_(0), convert_every_(1), spacing_(0.0), r_sphere_(0.0),
      k_new_(0.0), c_new_(0.0), kappa_new_(0.0), next_tag_(0), pending_(false), n_converted_(0.0),
      e_created_local_(0.0), fix_f_(NULL), rigid_(NULL), integ_bit_(0), vft_(false), vft_a_(0.0), vft_b_(0.0), vft_c_(0.0),
      eta_ref_(1.0), t_floor_(0.0), vft_every_(1), log_eta_sum_local_(0.0), mass_local_(0.0), in_setup_(false),
      members_stale_(true), geo_valid_(false),
      fix_q_(NULL), nmax_(0), buf_(NULL), dash_(NULL), reverse_mode_(3), comm_mode_(0),
      q_dashpot_local_(0.0), e_bond_local_(0.0), e_area_local_(0.0) {
  static char msg[640];   // static: LIGGGHTS prints it again at exit
  if (narg < 5 || strcmp(arg[3], "file") != 0)
    error->all(FLERR, "fix melt/cluster: expected 'fix ID group melt/cluster file <topology file> [thermal] "
                      "[convert ...] [vft ...]'");
  if (!atom->radius_flag || !atom->rmass_flag)
    error->all(FLERR, "fix melt/cluster needs atom_style granular (per-atom masses)");
  if (atom->map_style == 0)
    error->all(FLERR, "fix melt/cluster needs 'atom_modify map array' (it finds members by tag)");
  int iarg = 5;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "thermal") == 0) {
      thermal_ = true;
      iarg += 1;
    } else if (strcmp(arg[iarg], "convert") == 0 && iarg + 10 < narg && strcmp(arg[iarg + 9], "every") == 0) {
      convert_ = thermal_ = true;
      solid_type_ = atoi(arg[iarg + 1]);
      melt_type_ = atoi(arg[iarg + 2]);
      const int g = group->find(arg[iarg + 3]);
      spacing_ = atof(arg[iarg + 4]);
      r_sphere_ = atof(arg[iarg + 5]);
      k_new_ = atof(arg[iarg + 6]);
      c_new_ = atof(arg[iarg + 7]);
      kappa_new_ = atof(arg[iarg + 8]);
      convert_every_ = atoi(arg[iarg + 10]);
      if (solid_type_ < 1 || solid_type_ > atom->ntypes || melt_type_ < 1 || melt_type_ > atom->ntypes ||
          solid_type_ == melt_type_ || g < 0 || !(spacing_ > 0.0) || !(r_sphere_ > 0.0) || !(k_new_ >= 0.0) ||
          !(c_new_ >= 0.0) || !(kappa_new_ >= 0.0) || convert_every_ < 1) {
        snprintf(msg, sizeof msg, "fix melt/cluster: 'convert <solid type> <melt type> <melt group> <spacing m> "
                 "<sphere radius m> <k N/m> <c N s/m> <kappa N/m> every <N>': two different atom types (1..%d), "
                 "an existing group, spacing and radius > 0, k, c, kappa >= 0, N >= 1", atom->ntypes);
        error->all(FLERR, msg);
      }
      melt_bit_ = group->bitmask[g];
      if (!atom->molecule_flag)
        error->all(FLERR, "fix melt/cluster: 'convert' gives the new spheres their grain's molecule id: "
                          "use atom_style hybrid granular molecular");
      iarg += 11;
    } else if (strcmp(arg[iarg], "clumps") == 0 && iarg + 2 < narg) {
      rigid_id_ = arg[iarg + 1];
      const int g = group->find(arg[iarg + 2]);
      if (g < 0) {
        snprintf(msg, sizeof msg, "fix melt/cluster: 'clumps <fix rigid/clumps id> <group>': no group '%s' "
                 "(the group that integrates the new spheres)", arg[iarg + 2]);
        error->all(FLERR, msg);
      }
      integ_bit_ = group->bitmask[g];
      iarg += 3;
    } else if (strcmp(arg[iarg], "vft") == 0 && iarg + 6 < narg && strcmp(arg[iarg + 5], "every") == 0) {
      vft_ = true;
      vft_a_ = atof(arg[iarg + 1]);
      vft_b_ = atof(arg[iarg + 2]);
      vft_c_ = atof(arg[iarg + 3]);
      eta_ref_ = atof(arg[iarg + 4]);
      vft_every_ = atoi(arg[iarg + 6]);
      if (!(vft_b_ > 0.0) || !(vft_c_ >= 0.0) || !(eta_ref_ > 0.0) || vft_every_ < 1)
        error->all(FLERR, "fix melt/cluster: 'vft <A> <B K> <C K> <eta_ref Pa s> every <N>': B > 0, C >= 0, "
                          "eta_ref > 0, N >= 1 (log10 eta = A + B / (T - C))");
      iarg += 7;
    } else {
      snprintf(msg, sizeof msg, "fix melt/cluster: unknown keyword '%s'; allowed after 'file <topology>': "
               "'thermal', 'convert <solid type> <melt type> <melt group> <spacing> <sphere radius> <k> <c> "
               "<kappa> every <N>', 'clumps <fix rigid/clumps id> <group>', 'vft <A> <B> <C> <eta_ref> every <N>'",
               arg[iarg]);
      error->all(FLERR, msg);
    }
  }
  if (!rigid_id_.empty() && !convert_)
    error->all(FLERR, "fix melt/cluster: 'clumps' goes with 'convert' (it names the bodies that melt)");
  if (vft_ && !thermal_)
    error->all(FLERR, "fix melt/cluster: 'vft' needs the clusters' temperatures: add 'thermal' (or 'convert')");
  read_topology(arg[4]);
  // the lowest temperature the law is used at: 10 K above its divergence
  t_floor_ = vft_c_ + 10.0;
  vector_flag = 1;
  size_vector = 7;
  global_freq = 1;
  extvector = -1;
  memory->create(extlist, size_vector, "melt/cluster:extlist");
  for (int k = 0; k < size_vector; k++) extlist[k] = k < 4 ? 1 : 0;
  comm_forward = 5;
  comm_reverse = 4;
  // on several ranks, Verlet calls Comm::setup (and with it extend_cut_ghost) at every
  // reneighbouring, so the ghosts follow what the clusters span as they deform and appear
  if (comm->nprocs > 1) box_change_domain = 1;
  if (convert_) {
    force_reneighbor = 1;
    next_reneighbor = -1;
    restart_global = 1;
  }
}

FixMeltCluster::~FixMeltCluster() {
  memory->destroy(buf_);
  memory->destroy(dash_);
  memory->destroy(extlist);
}
int FixMeltCluster::setmask() {
  int mask = PRE_FORCE | PRE_NEIGHBOR | POST_FORCE;
  if (convert_) mask |= PRE_EXCHANGE | END_OF_STEP;
  return mask;
}

void FixMeltCluster::add_cluster(const Cluster &cl) {
  if (cl.n_members > max_members_) max_members_ = cl.n_members;
  clusters_.push_back(cl);
  index_.resize(members_.size(), -1);
}

void FixMeltCluster::read_topology(const char *path) {
  std::ifstream in(path);
  static char msg[512];   // static: LIGGGHTS prints it again at exit
  if (!in) {
    snprintf(msg, sizeof msg, "fix melt/cluster: cannot open topology file '%s'", path);
    error->all(FLERR, msg);
  }
  std::stringstream body;
  std::string line;
  while (std::getline(in, line))
    if (line.empty() || line[0] != '#') body << line << '\n';
  std::string word;
  int version = 0, n = -1;
  body >> word;
  if (word == "melt/cluster") body >> word >> version;
  if (word != "topology" || version != 1) {
    snprintf(msg, sizeof msg, "fix melt/cluster: '%s' is not a topology file of version 1", path);
    error->all(FLERR, msg);
  }
  body >> word >> n;
  if (word != "clusters" || n < 0) {
    snprintf(msg, sizeof msg, "fix melt/cluster: '%s': expected 'clusters <N>'", path);
    error->all(FLERR, msg);
  }
  for (int c = 0; c < n; c++) {
    Cluster cl;
    body >> word >> cl.grain >> cl.n_members >> cl.n_bonds >> cl.n_tris;
    if (!body || word != "cluster" || cl.n_members < 1 || cl.n_bonds < 0 || cl.n_tris < 0) {
      snprintf(msg, sizeof msg, "fix melt/cluster: '%s': cluster %d: expected "
               "'cluster <grain id> <members> <bonds> <triangles>'", path, c + 1);
      error->all(FLERR, msg);
    }
    cl.first_member = members_.size();
    cl.first_bond = bonds_.size();
    cl.first_tri = tris_.size();
    for (int m = 0; m < cl.n_members; m++) {
      int tag;
      body >> tag;
      members_.push_back(tag);
    }
    for (int b = 0; b < cl.n_bonds; b++) {
      Bond bd;
      body >> bd.a >> bd.b >> bd.r0 >> bd.k >> bd.c;
      bd.h = -1.0;
      bd.decay = 1.0;
      bd.c0 = bd.c;
      bool ok = body && bd.a >= 0 && bd.b >= 0 && bd.a < cl.n_members && bd.b < cl.n_members &&
                bd.a != bd.b && bd.r0 > 0.0 && bd.k >= 0.0 && bd.c >= 0.0;
      if (!ok) {
        snprintf(msg, sizeof msg, "fix melt/cluster: '%s': cluster %d (grain %d), bond %d: expected "
                 "'<a> <b> <r0 > 0> <k >= 0> <c >= 0>' with a != b member indices below %d",
                 path, c + 1, cl.grain, b + 1, cl.n_members);
        error->all(FLERR, msg);
      }
      bonds_.push_back(bd);
    }
    for (int t = 0; t < cl.n_tris; t++) {
      Triangle tr;
      body >> tr.a >> tr.b >> tr.c >> tr.area0 >> tr.kappa;
      bool ok = body && tr.a >= 0 && tr.b >= 0 && tr.c >= 0 && tr.a < cl.n_members &&
                tr.b < cl.n_members && tr.c < cl.n_members && tr.area0 > 0.0 && tr.kappa >= 0.0;
      if (!ok) {
        snprintf(msg, sizeof msg, "fix melt/cluster: '%s': cluster %d (grain %d), triangle %d: "
                 "expected '<a> <b> <c> <A0 > 0> <kappa >= 0>' member indices below %d",
                 path, c + 1, cl.grain, t + 1, cl.n_members);
        error->all(FLERR, msg);
      }
      tris_.push_back(tr);
    }
    add_cluster(cl);
  }
}

void FixMeltCluster::init() {
  if (force->newton_pair)
    error->all(FLERR, "fix melt/cluster needs newton off (as fix heat/friction)");
  if (domain->triclinic)
    error->all(FLERR, "fix melt/cluster needs an orthogonal box (its minimum image is the orthogonal rule)");
  fix_q_ = static_cast<FixPropertyAtom *>(
      modify->find_fix_property("frictionHeat", "property/atom", "scalar", 0, 0, style, false));
  if (fix_q_ == NULL)
    error->all(FLERR, "fix melt/cluster gives its dashpots' heat to fix heat/friction's per-atom "
                      "frictionHeat: define fix heat/friction too (after this fix)");
  // this fix's pre_force must come before heat/friction's (it saves the velocities the pair sees)
  int me = -1, heat = -1;
  for (int i = 0; i < modify->nfix; i++) {
    if (modify->fix[i] == this) me = i;
    if (strcmp(modify->fix[i]->style, "heat/friction") == 0) heat = i;
  }
  if (heat >= 0 && heat < me)
    error->all(FLERR, "fix melt/cluster must be defined before fix heat/friction (its dashpot update "
                      "changes the velocities that heat/friction saves in its pre_force)");
  heat_ = heat >= 0 ? static_cast<FixHeatFriction *>(modify->fix[heat]) : NULL;
  fix_c_ = static_cast<FixPropertyAtom *>(
      modify->find_fix_property("conductedHeat", "property/atom", "scalar", 0, 0, style, false));
  if ((vft_ || convert_) && (heat_ == NULL || !heat_->conducts()))
    error->all(FLERR, "fix melt/cluster: 'vft' and 'convert' need temperatures: fix heat/friction with "
                      "'conduct' (and 'melt_at' for 'convert')");
  if (convert_) {
    fix_f_ = static_cast<FixPropertyAtom *>(
        modify->find_fix_property("meltFraction", "property/atom", "scalar", 0, 0, style, false));
    if (fix_f_ == NULL)
      error->all(FLERR, "fix melt/cluster: 'convert' needs fix heat/friction's 'melt_at' (per-atom meltFraction)");
    const int nt = atom->ntypes;
    FixPropertyGlobal *ym = static_cast<FixPropertyGlobal *>(
        modify->find_fix_property("youngsModulus", "property/global", "peratomtype", nt, 0, style));
    FixPropertyGlobal *pr = static_cast<FixPropertyGlobal *>(
        modify->find_fix_property("poissonsRatio", "property/global", "peratomtype", nt, 0, style));
    if (!rigid_id_.empty()) {
      const int r = modify->find_fix(rigid_id_.c_str());
      rigid_ = r >= 0 ? dynamic_cast<FixRigidClumps *>(modify->fix[r]) : NULL;
      if (rigid_ == NULL) {
        static char m2[400];
        snprintf(m2, sizeof m2, "fix melt/cluster: 'clumps %s': no fix rigid/clumps of that id (a clumped grain "
                 "that melts needs a body that can be retired: fix rigid/clumps, not fix rigid)", rigid_id_.c_str());
        error->all(FLERR, m2);
      }
    }
    young_.assign(nt + 1, 0.0);
    poisson_.assign(nt + 1, 0.0);
    for (int t = 1; t <= nt; t++) {
      young_[t] = ym->compute_vector(t - 1);
      poisson_[t] = pr->compute_vector(t - 1);
    }
  }
}

void FixMeltCluster::setup(int vflag) {
  if (convert_) {
    int mx = 0, all = 0;
    for (int i = 0; i < atom->nlocal; i++) mx = atom->tag[i] > mx ? atom->tag[i] : mx;
    MPI_Allreduce(&mx, &all, 1, MPI_INT, MPI_MAX, world);
    if (all + 1 > next_tag_) next_tag_ = all + 1;
  }
  find_members();
  members_stale_ = false;
  geo_valid_ = false;
  grow();
  for (int i = 0; i < 2 * nmax_; i++) dash_[i] = 0.0;     // no dashpot update before step 1
  in_setup_ = true;
  post_force(vflag);
  in_setup_ = false;
}

void FixMeltCluster::grow() {
  const int nall = atom->nlocal + atom->nghost;
  if (nall > nmax_) {
    nmax_ = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(buf_);
    memory->destroy(dash_);
    memory->create(buf_, 4 * nmax_, "melt/cluster:buf");
    memory->create(dash_, 2 * nmax_, "melt/cluster:dash");
    for (int i = 0; i < 2 * nmax_; i++) dash_[i] = 0.0;
  }
}

// The clusters this rank handles (anchor local) and the atom index of each member.  A
// member that cannot be found stops the run on every rank (error->one would print on the
// screen only, which the stages turn off), naming the first such atom.
void FixMeltCluster::find_members() {
  mine_.clear();
  const int nlocal = atom->nlocal;
  int lost[3] = {0, 0, 0};       // atom tag, its grain, the anchor
  for (size_t c = 0; c < clusters_.size(); c++) {
    const Cluster &cl = clusters_[c];
    const int *tags = &members_[cl.first_member];
    int *idx = &index_[cl.first_member];
    const int anchor = atom->map(tags[0]);
    if (anchor < 0 || anchor >= nlocal) {
      idx[0] = -1;
      continue;
    }
    for (int m = 0; m < cl.n_members; m++) {
      const int j = m == 0 ? anchor : domain->closest_image(anchor, atom->map(tags[m]));
      if (j < 0 && lost[0] == 0) {
        lost[0] = tags[m];
        lost[1] = cl.grain;
        lost[2] = tags[0];
      }
      idx[m] = j < 0 ? anchor : j;
    }
    mine_.push_back(c);
  }
  int any[3];
  MPI_Allreduce(lost, any, 3, MPI_INT, MPI_MAX, world);
  if (any[0]) {
    static char msg[512];   // static: LIGGGHTS prints it again at exit
    snprintf(msg, sizeof msg, "fix melt/cluster: atom %d of the cluster of grain %d is not within "
             "the ghost cut-off of its anchor %d at step " BIGINT_FORMAT " (lost atom, cluster torn apart, "
             "or a ghost cut-off below the cluster's size: raise it with 'communicate ... cutoff')",
             any[0], any[1], any[2], update->ntimestep);
    error->all(FLERR, msg);
  }
}

// The ghost cut-off the clusters need (Comm::setup takes the largest of the pair's and the
// fixes'; called on every rank alike).  Each cluster's rank finds its members among its own
// atoms and ghosts (find_members), so a member must be a ghost wherever its anchor is local:
// with LIGGGHTS' granular borders an atom is sent to the next subdomain when it lies within
// cut / 2 + skin / 2 + its radius of the boundary, so cut >= 2 E, E the farthest member from
// its anchor, is enough.  E is measured now from the atoms' positions (each anchor's by one
// sum over the ranks, then each rank its local members): clusters stretch as they flow, far
// beyond their lattice (V10 at 900 um: 1.4 um against 1.05 um for the largest grain's
// lattice), and a grain converted at this reneighbouring has its spheres already (map set).
// One rank: every member is local, nothing to add.
double FixMeltCluster::extend_cut_ghost() {
  if (comm->nprocs == 1 || clusters_.empty()) return 0.0;
  const int nc = clusters_.size(), nlocal = atom->nlocal;
  double **x = atom->x;
  std::vector<double> a(2 * nc, 0.0), all(2 * nc, 0.0);
  for (int c = 0; c < nc; c++) {
    const int j = atom->map(members_[clusters_[c].first_member]);
    if (j >= 0 && j < nlocal) {
      a[2 * c] = x[j][0];
      a[2 * c + 1] = x[j][1];
    }
  }
  MPI_Allreduce(&a[0], &all[0], 2 * nc, MPI_DOUBLE, MPI_SUM, world);
  double e = 0.0, e_all = 0.0;
  for (int c = 0; c < nc; c++) {
    const Cluster &cl = clusters_[c];
    for (int m = 1; m < cl.n_members; m++) {
      const int j = atom->map(members_[cl.first_member + m]);
      if (j < 0 || j >= nlocal) continue;
      double dx = x[j][0] - all[2 * c], dy = x[j][1] - all[2 * c + 1];
      min_image(dx, dy);
      const double d = sqrt(dx * dx + dy * dy);
      if (d > e) e = d;
    }
  }
  MPI_Allreduce(&e, &e_all, 1, MPI_DOUBLE, MPI_MAX, world);
  return 2.0 * 1.05 * e_all;
}

// Sum the ghosts' increments in buf_ (width values per atom) into their owners' entries.
void FixMeltCluster::send_back(int width) {
  reverse_mode_ = width;
  comm->reverse_comm_fix(this);
}

void FixMeltCluster::pre_neighbor() { members_stale_ = true; }

// Each bond of this rank's clusters at this step's positions (geo_): pre_force's two dashpot
// sweeps and post_force's springs read it.  Once a step: the atoms do not move between the two;
// post_force calls it at setup, where no pre_force came first.
void FixMeltCluster::measure_bonds() {
  if (geo_.size() < GEO * bonds_.size()) geo_.resize(GEO * bonds_.size());
  double **x = atom->x;
  const double *mass = atom->rmass;
  for (size_t n = 0; n < mine_.size(); n++) {
    const Cluster &cl = clusters_[mine_[n]];
    const int *idx = &index_[cl.first_member];
    const Bond *bonds = &bonds_[cl.first_bond];
    double *geo = &geo_[GEO * cl.first_bond];
    for (int k = 0; k < cl.n_bonds; k++) {
      const int ia = idx[bonds[k].a], ib = idx[bonds[k].b];
      double dx = x[ia][0] - x[ib][0], dy = x[ia][1] - x[ib][1];
      min_image(dx, dy);
      const double r = sqrt(dx * dx + dy * dy), ma = mass[ia], mb = mass[ib];
      double *gb = geo + GEO * k;
      gb[0] = dx;
      gb[1] = dy;
      gb[2] = r;
      gb[3] = dx / r;
      gb[4] = dy / r;
      gb[5] = ma * mb / (ma + mb);
    }
  }
  geo_valid_ = true;
}

void FixMeltCluster::pre_force(int) {
  if (members_stale_) {
    find_members();
    members_stale_ = false;
  }
  grow();
  // no cluster yet (a run melting on the fly, before its first melt; the same on every
  // rank): nothing to do, no communication; dash_ holds zeros since it was made
  if (clusters_.empty()) return;
  if (thermal_) equalize_heat();
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  double **x = atom->x, **v = atom->v;
  const double *mass = atom->rmass;
  double *q = fix_q_->vector_atom;
  for (int i = 0; i < 4 * nall; i++) buf_[i] = 0.0;
  for (int i = 0; i < nlocal; i++) {      // the velocities before the update, for dash_
    dash_[2 * i] = v[i][0];
    dash_[2 * i + 1] = v[i][1];
  }
  const double half = 0.5 * update->dt;
  std::vector<double> vel(2 * max_members_), heat(max_members_);
  measure_bonds();
  for (size_t n = 0; n < mine_.size(); n++) {
    const Cluster &cl = clusters_[mine_[n]];
    const int *idx = &index_[cl.first_member];
    for (int m = 0; m < cl.n_members; m++) {
      vel[2 * m] = v[idx[m]][0];
      vel[2 * m + 1] = v[idx[m]][1];
      heat[m] = 0.0;
    }
    Bond *bonds = &bonds_[cl.first_bond];
    const double *geo = &geo_[GEO * cl.first_bond];
    for (int sweep = 0; sweep < 2; sweep++) {
      for (int k = 0; k < cl.n_bonds; k++) {
        const int kb = sweep == 0 ? k : cl.n_bonds - 1 - k;
        Bond &b = bonds[kb];
        if (b.c == 0.0) continue;
        const int ia = idx[b.a], ib = idx[b.b];
        const double *gb = geo + GEO * kb;
        const double ex = gb[3], ey = gb[4];
        double *va = &vel[2 * b.a], *vb = &vel[2 * b.b];
        const double u = (va[0] - vb[0]) * ex + (va[1] - vb[1]) * ey;
        const double ma = mass[ia], mb = mass[ib], mu = gb[5];
        if (b.h != half) {
          b.decay = exp(-b.c * half / mu);
          b.h = half;
        }
        const double u1 = u * b.decay;
        const double J = mu * (u - u1);          // impulse on b along e_ab (on a: -J)
        va[0] -= J / ma * ex;
        va[1] -= J / ma * ey;
        vb[0] += J / mb * ex;
        vb[1] += J / mb * ey;
        const double de = 0.5 * mu * (u * u - u1 * u1);
        heat[b.a] += 0.5 * de;
        heat[b.b] += 0.5 * de;
        q_dashpot_local_ += de;
      }
    }
    for (int m = 0; m < cl.n_members; m++) {
      const int i = idx[m];
      if (i < nlocal) {
        v[i][0] = vel[2 * m];
        v[i][1] = vel[2 * m + 1];
        q[i] += heat[m];
      } else {
        double *bb = buf_ + 4 * i;
        bb[0] += vel[2 * m] - v[i][0];
        bb[1] += vel[2 * m + 1] - v[i][1];
        bb[3] += heat[m];
      }
    }
  }
  send_back(4);
  for (int i = 0; i < nlocal; i++) {
    const double *bb = buf_ + 4 * i;
    v[i][0] += bb[0];
    v[i][1] += bb[1];
    q[i] += bb[3];
    dash_[2 * i] = v[i][0] - dash_[2 * i];
    dash_[2 * i + 1] = v[i][1] - dash_[2 * i + 1];
  }
  // the new velocities and the changes to every ghost (the pair and heat/friction read them)
  comm->forward_comm_fix(this);
}

void FixMeltCluster::post_force(int) {
  grow();
  if (clusters_.empty()) {
    e_bond_local_ = e_area_local_ = 0.0;
    return;
  }
  if (!geo_valid_) measure_bonds();       // at setup (no pre_force before it)
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  double **x = atom->x, **f = atom->f;
  for (int i = 0; i < 4 * nall; i++) buf_[i] = 0.0;
  double e_bond = 0.0, e_area = 0.0;
  for (size_t n = 0; n < mine_.size(); n++) {
    const Cluster &cl = clusters_[mine_[n]];
    const int *idx = &index_[cl.first_member];
    const Bond *bonds = &bonds_[cl.first_bond];
    for (int k = 0; k < cl.n_bonds; k++) {
      const Bond &b = bonds[k];
      const int ia = idx[b.a], ib = idx[b.b];
      const double *gb = &geo_[GEO * (cl.first_bond + k)];
      const double dx = gb[0], dy = gb[1], r = gb[2];
      const double stretch = r - b.r0;
      const double g = -b.k * stretch / r;      // F_a = g (x_a - x_b)
      double *fa = buf_ + 4 * ia, *fb = buf_ + 4 * ib;
      fa[0] += g * dx;
      fa[1] += g * dy;
      fb[0] -= g * dx;
      fb[1] -= g * dy;
      e_bond += 0.5 * b.k * stretch * stretch;
    }
    const Triangle *tris = &tris_[cl.first_tri];
    for (int k = 0; k < cl.n_tris; k++) {
      const Triangle &t = tris[k];
      const double *xa = x[idx[t.a]], *xb = x[idx[t.b]], *xc = x[idx[t.c]];
      // edges from a, as the closest images (a periodic cluster may span the box)
      double e1x = xb[0] - xa[0], e1y = xb[1] - xa[1];
      double e2x = xc[0] - xa[0], e2y = xc[1] - xa[1];
      min_image(e1x, e1y);
      min_image(e2x, e2y);
      const double area = 0.5 * (e1x * e2y - e2x * e1y);
      const double excess = area - t.area0;
      // F = -dE/dx, E = kappa excess^2 / (2 A0), with dA/dx_a = (y_b - y_c, x_c - x_b) / 2,
      // dA/dx_b = (y_c - y_a, x_a - x_c) / 2, dA/dx_c = (y_a - y_b, x_b - x_a) / 2
      const double g = -0.5 * t.kappa * excess / t.area0;
      double *fa = buf_ + 4 * idx[t.a], *fb = buf_ + 4 * idx[t.b], *fc = buf_ + 4 * idx[t.c];
      fa[0] += g * (e1y - e2y);
      fa[1] += g * (e2x - e1x);
      fb[0] += g * e2y;
      fb[1] -= g * e2x;
      fc[0] -= g * e1y;
      fc[1] += g * e1x;
      e_area += 0.5 * t.kappa * excess * excess / t.area0;
    }
  }
  e_bond_local_ = e_bond;
  e_area_local_ = e_area;
  geo_valid_ = false;         // the next step moves the atoms
  send_back(3);
  // The drift of this step used the velocities before the dashpot update (pre_force), so
  // the springs' and area terms' energy changed by their work at those velocities, not at
  // the full-step ones that velocity Verlet's kinetic energy change pairs with them: the
  // difference, -F.dv dt / 2 per atom (dv: the dashpot's change), is the dashpots' too
  // (their interplay with the springs in the split step); it goes with their heat.
  double *q = fix_q_->vector_atom;
  const double dt = update->dt;
  double split = 0.0;
  for (int i = 0; i < nlocal; i++) {
    f[i][0] += buf_[4 * i];
    f[i][1] += buf_[4 * i + 1];
    const double dq = -0.5 * dt * (buf_[4 * i] * dash_[2 * i] + buf_[4 * i + 1] * dash_[2 * i + 1]);
    q[i] += dq;
    split += dq;
  }
  q_dashpot_local_ += split;
  // the new dashpots, from this step's temperatures (fix heat/friction's, local and ghost;
  // not at setup, before its pre_force has computed them: a resumed run keeps the dashpots
  // of its restart file)
  if (vft_ && !in_setup_ && update->ntimestep % vft_every_ == 0) update_viscosity();
}

int FixMeltCluster::pack_comm(int n, int *list, double *buf, int, int *) {
  double **v = atom->v;
  int m = 0;
  if (comm_mode_ == 1) {                 // the heat of the ghosts (equalize_heat)
    const double *q = fix_q_->vector_atom, *c = fix_c_ ? fix_c_->vector_atom : NULL;
    for (int k = 0; k < n; k++) {
      buf[m++] = q[list[k]];
      buf[m++] = c ? c[list[k]] : 0.0;
    }
    return 2;
  }
  for (int k = 0; k < n; k++) {
    const double *vi = v[list[k]];
    buf[m++] = vi[0];
    buf[m++] = vi[1];
    buf[m++] = vi[2];
    buf[m++] = dash_[2 * list[k]];
    buf[m++] = dash_[2 * list[k] + 1];
  }
  return 5;   // per atom (LIGGGHTS' Comm, as fix heat/friction's)
}

void FixMeltCluster::unpack_comm(int n, int first, double *buf) {
  double **v = atom->v;
  int m = 0;
  if (comm_mode_ == 1) {
    double *q = fix_q_->vector_atom, *c = fix_c_ ? fix_c_->vector_atom : NULL;
    for (int i = first; i < first + n; i++) {
      q[i] = buf[m++];
      if (c) c[i] = buf[m];
      m++;
    }
    return;
  }
  for (int i = first; i < first + n; i++) {
    v[i][0] = buf[m++];
    v[i][1] = buf[m++];
    v[i][2] = buf[m++];
    dash_[2 * i] = buf[m++];
    dash_[2 * i + 1] = buf[m++];
  }
}

int FixMeltCluster::pack_reverse_comm(int n, int first, double *buf) {
  int m = 0;
  for (int i = first; i < first + n; i++)
    for (int c = 0; c < reverse_mode_; c++) buf[m++] = buf_[4 * i + c];
  return reverse_mode_;
}

void FixMeltCluster::unpack_reverse_comm(int n, int *list, double *buf) {
  int m = 0;
  for (int k = 0; k < n; k++)
    for (int c = 0; c < reverse_mode_; c++) buf_[4 * list[k] + c] += buf[m++];
}

double FixMeltCluster::compute_vector(int n) {
  if (n == 4) return n_converted_;                 // the same on every rank
  if (n == 5) return (double)clusters_.size();
  double all = 0.0;
  if (n == 6) {
    // mass-weighted mean log10 viscosity of the clusters at the last update (0: none)
    double local[2] = {log_eta_sum_local_, mass_local_}, sum[2];
    MPI_Allreduce(local, sum, 2, MPI_DOUBLE, MPI_SUM, world);
    return sum[1] > 0.0 ? sum[0] / sum[1] : 0.0;
  }
  const double values[4] = {q_dashpot_local_, e_bond_local_, e_area_local_, e_created_local_};
  MPI_Allreduce(const_cast<double *>(&values[n]), &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixMeltCluster::memory_usage() {
  return 4.0 * sizeof(double) * nmax_ + sizeof(int) * 2.0 * members_.size() +
         sizeof(Bond) * bonds_.size() + sizeof(Triangle) * tris_.size();
}

// ---------------------------------------------------------------------------------------
// Each cluster one thermal node ('thermal'): its heat (created and conducted) shared among
// its spheres by mass, every step before the heat fix reads the temperatures.  The anchor's
// rank sets its members (ghost members' values come by a forward communication and their
// changes go back to their owners by a reverse one).  Sums are kept exactly: the shares of
// a cluster add up to its total to rounding.
void FixMeltCluster::equalize_heat() {
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  const double *mass = atom->rmass;
  comm_mode_ = 1;
  comm->forward_comm_fix(this);
  comm_mode_ = 0;
  double *q = fix_q_->vector_atom, *c = fix_c_ ? fix_c_->vector_atom : NULL;
  for (int i = 0; i < 4 * nall; i++) buf_[i] = 0.0;
  for (size_t n = 0; n < mine_.size(); n++) {
    const Cluster &cl = clusters_[mine_[n]];
    const int *idx = &index_[cl.first_member];
    double qs = 0.0, cs = 0.0, ms = 0.0;
    for (int m = 0; m < cl.n_members; m++) {
      const int i = idx[m];
      qs += q[i];
      if (c) cs += c[i];
      ms += mass[i];
    }
    for (int m = 0; m < cl.n_members; m++) {
      const int i = idx[m];
      const double share = mass[i] / ms;
      if (i < nlocal) {
        q[i] = qs * share;
        if (c) c[i] = cs * share;
      } else {
        buf_[4 * i] = qs * share - q[i];
        if (c) buf_[4 * i + 1] = cs * share - c[i];
      }
    }
  }
  send_back(2);
  for (int i = 0; i < nlocal; i++) {
    q[i] += buf_[4 * i];
    if (c) c[i] += buf_[4 * i + 1];
  }
}

// The dashpots of every cluster this rank handles from its temperature (mass-weighted mean
// of its spheres', as fix heat/friction computed them this step): c = c0 eta(T) / eta_ref.
void FixMeltCluster::update_viscosity() {
  const double *temp = heat_->temperatures();
  const double *mass = atom->rmass;
  log_eta_sum_local_ = mass_local_ = 0.0;
  for (size_t n = 0; n < mine_.size(); n++) {
    const Cluster &cl = clusters_[mine_[n]];
    const int *idx = &index_[cl.first_member];
    double mt = 0.0, ms = 0.0;
    for (int m = 0; m < cl.n_members; m++) {
      mt += mass[idx[m]] * temp[idx[m]];
      ms += mass[idx[m]];
    }
    double t = mt / ms;
    if (t < t_floor_) t = t_floor_;
    const double log_eta = vft_a_ + vft_b_ / (t - vft_c_);
    const double factor = pow(10.0, log_eta) / eta_ref_;
    Bond *bonds = &bonds_[cl.first_bond];
    for (int k = 0; k < cl.n_bonds; k++) {
      bonds[k].c = bonds[k].c0 * factor;
      bonds[k].h = -1.0;                 // its decay is computed again at the next step
    }
    log_eta_sum_local_ += ms * log_eta;
    mass_local_ += ms;
  }
}

// Is a grain ready (its latent heat paid)?  Then the next step reneighbours, and its
// pre_exchange converts it.  (heat/friction's end_of_step comes after this one: the
// fraction seen is the previous step's, one step of delay.)
void FixMeltCluster::end_of_step() {
  if (update->ntimestep % convert_every_) return;
  const int nlocal = atom->nlocal;
  const int *type = atom->type;
  const double *f = fix_f_->vector_atom;
  int any = 0, all = 0;
  for (int i = 0; i < nlocal && !any; i++)
    if (type[i] == solid_type_ && f[i] >= 1.0) any = 1;
  MPI_Allreduce(&any, &all, 1, MPI_INT, MPI_MAX, world);
  if (all) {
    pending_ = true;
    next_reneighbor = update->ntimestep + 1;
  }
}

// Normal elastic energy of a Hertz overlap between atom types ti, tj of radii ri, rj at
// distance d (J): 8/15 Y* sqrt(R*) delta^(5/2) = 2/5 F_n delta, the audit's (coupling/energy.py).
double FixMeltCluster::pair_energy(int ti, int tj, double ri, double rj, double d) const {
  const double delta = ri + rj - d;
  if (delta <= 0.0) return 0.0;
  const double ystar = 1.0 / ((1.0 - poisson_[ti] * poisson_[ti]) / young_[ti] +
                              (1.0 - poisson_[tj] * poisson_[tj]) / young_[tj]);
  const double rstar = ri * rj / (ri + rj);
  return 8.0 / 15.0 * ystar * sqrt(rstar) * delta * delta * sqrt(delta);
}

namespace {
const int NV = 13;   // per converted grain: tag, x, y, vx, vy, wz, m, R, q, c, image, mask, mineral
struct Site { double x, y; };
// a lattice's sites (x, y pairs) about their mean: the cluster's centre of mass at the grain's
std::vector<Site> centred_sites(const std::vector<double> &xy) {
  const int n = xy.size() / 2;
  double cx = 0.0, cy = 0.0;
  for (int k = 0; k < n; k++) {
    cx += xy[2 * k];
    cy += xy[2 * k + 1];
  }
  cx /= n;
  cy /= n;
  std::vector<Site> out(n);
  for (int k = 0; k < n; k++) out[k] = Site{xy[2 * k] - cx, xy[2 * k + 1] - cy};
  return out;
}
}

// A converted grain's cluster: n members with new tags (returned: the first), the lattice's
// bonds and triangles, its dashpots at the viscosity of its temperature (heat h, mass m)
int FixMeltCluster::new_cluster(int grain, int n, const std::vector<int> &bl, const std::vector<int> &tl, double h,
                                double m, int mineral) {
  Cluster cl;
  cl.grain = grain;
  cl.first_member = members_.size();
  cl.n_members = n;
  cl.first_bond = bonds_.size();
  cl.n_bonds = bl.size() / 2;
  cl.first_tri = tris_.size();
  cl.n_tris = tl.size() / 3;
  const int first = next_tag_;
  for (int k = 0; k < n; k++) members_.push_back(next_tag_ + k);
  next_tag_ += n;
  double factor = 1.0;
  if (vft_) {
    double t = heat_->temperature_of(h, m, mineral);
    if (t < t_floor_) t = t_floor_;
    factor = pow(10.0, vft_a_ + vft_b_ / (t - vft_c_)) / eta_ref_;
  }
  for (int b = 0; b < cl.n_bonds; b++) {
    Bond bd = {bl[2 * b], bl[2 * b + 1], spacing_, k_new_, c_new_ * factor, c_new_, -1.0, 1.0};
    bonds_.push_back(bd);
  }
  const double area0 = sqrt(3.0) / 4.0 * spacing_ * spacing_;
  for (int t = 0; t < cl.n_tris; t++) {
    Triangle tr = {tl[3 * t], tl[3 * t + 1], tl[3 * t + 2], area0, kappa_new_};
    tris_.push_back(tr);
  }
  add_cluster(cl);
  return first;
}

// One melt sphere of a converted grain, a local atom of this rank, melt fraction 1
void FixMeltCluster::create_sphere(const double *coord, int tag, int mask, tagint image, const double *v, double w,
                                   double ms, int mol, double q, double c, double mineral) {
  atom->avec->create_atom(melt_type_, const_cast<double *>(coord));
  const int m = atom->nlocal - 1;
  atom->tag[m] = tag;
  atom->mask[m] = mask;
  atom->image[m] = image;
  atom->v[m][0] = v[0];
  atom->v[m][1] = v[1];
  atom->v[m][2] = 0.0;
  atom->omega[m][0] = atom->omega[m][1] = 0.0;
  atom->omega[m][2] = w;
  atom->radius[m] = r_sphere_;
  atom->rmass[m] = ms;
  atom->density[m] = ms / (4.0 / 3.0 * M_PI * r_sphere_ * r_sphere_ * r_sphere_);
  atom->molecule[m] = mol;
  for (int j = 0; j < modify->nfix; j++)
    if (modify->fix[j]->create_attribute) modify->fix[j]->set_arrays(m);
  fix_q_->vector_atom[m] = q;
  if (fix_c_) fix_c_->vector_atom[m] = c;
  fix_f_->vector_atom[m] = 1.0;
  FixPropertyAtom *fix_min = heat_ ? heat_->mineral_property() : NULL;
  if (fix_min) fix_min->vector_atom[m] = mineral;
}

// The grains whose latent heat is paid become clusters, in place: the lattice of spacing s
// within R - r_s of the grain's centre (centred exactly), each sphere the grain's mass / n,
// velocity v + w' x r and spin w', with w' = I_grain w / I_cluster (angular momentum about
// the centre kept; I_grain = m R^2 / 2, I_cluster = sum m_s (r^2 + r_s^2 / 2), as LIGGGHTS
// integrates discs in 2D); the grain's created and conducted heat shared by mass, melt
// fraction 1; its molecule id the grain's (no contact inside a cluster).  Mass, momentum,
// angular momentum and heat are the grain's to rounding.  Kinetic energy changes by
// L^2 (1/I_cluster - 1/I_grain) / 2, and the contacts' normal elastic energy by what the
// grain's overlaps held against what the new spheres' hold: both are counted in vector [4]
// (energy the conversions created), which the energy audit adds to the wall's work.
// Every rank learns every conversion (one gather), so the topology stays the same
// everywhere; the owner of a grain creates its spheres and deletes it.
void FixMeltCluster::pre_exchange() {
  if (!pending_ || next_reneighbor != update->ntimestep) return;
  pending_ = false;
  if (rigid_) {
    convert_clumps();
    return;
  }
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  int *type = atom->type, *tag = atom->tag, *mask = atom->mask;
  double **x = atom->x, **v = atom->v, **omega = atom->omega;
  double *radius = atom->radius, *rmass = atom->rmass;
  const double *f = fix_f_->vector_atom, *q = fix_q_->vector_atom;
  const double *c = fix_c_ ? fix_c_->vector_atom : NULL;
  FixPropertyAtom *fix_min = heat_ ? heat_->mineral_property() : NULL;
  const double *mk = fix_min ? fix_min->vector_atom : NULL;
  std::vector<double> mine;
  std::vector<int> del;
  for (int i = 0; i < nlocal; i++)
    if (type[i] == solid_type_ && f[i] >= 1.0) {
      const double row[NV] = {(double)tag[i], x[i][0], x[i][1], v[i][0], v[i][1], omega[i][2], rmass[i],
                              radius[i], q[i], c ? c[i] : 0.0, (double)atom->image[i], (double)mask[i],
                              mk ? mk[i] : 0.0};
      mine.insert(mine.end(), row, row + NV);
      del.push_back(i);
    }
  const int nprocs = comm->nprocs;
  std::vector<int> counts(nprocs), displs(nprocs);
  int n_mine = mine.size();
  MPI_Allgather(&n_mine, 1, MPI_INT, &counts[0], 1, MPI_INT, world);
  int total = 0;
  for (int p = 0; p < nprocs; p++) {
    displs[p] = total;
    total += counts[p];
  }
  if (total == 0) return;
  std::vector<double> rows(total);
  MPI_Allgatherv(n_mine ? &mine[0] : NULL, n_mine, MPI_DOUBLE, &rows[0], &counts[0], &displs[0], MPI_DOUBLE, world);
  const int ng = total / NV;
  std::vector<int> order(ng);
  for (int g = 0; g < ng; g++) order[g] = g;
  for (int a = 1; a < ng; a++)            // by tag: the same topology on every rank
    for (int b = a; b > 0 && rows[NV * order[b]] < rows[NV * order[b - 1]]; b--) std::swap(order[b], order[b - 1]);
  std::vector<int> converting(atom->map_tag_max + 2, 0);
  for (int g = 0; g < ng; g++) converting[(int)rows[NV * g]] = 1;

  // every cluster's sites and topology, and the energies, before any atom is created (a new
  // atom takes the slot of the first ghost)
  std::vector<std::vector<Site> > sites(ng);
  std::vector<int> first_tag(ng);
  double created = 0.0;
  for (int o = 0; o < ng; o++) {
    const int g = order[o];
    const double *r = &rows[NV * g];
    std::vector<double> xy;
    std::vector<int> bl, tl;
    melt_lattice(r[7], spacing_, r_sphere_, xy, bl, tl);
    const int n = xy.size() / 2;
    sites[g] = centred_sites(xy);
    first_tag[g] = new_cluster((int)r[0], n, bl, tl, r[8] + r[9], r[6], (int)r[12]);
  }
  // the contacts' elastic energy: each owner its grain against every atom that stays, then
  // its spheres against them; the pairs among converted grains once, on rank 0
  // per grain of this rank: its row, and the spin w' its spheres get
  std::vector<int> g_of(del.size());
  std::vector<double> spin(del.size());
  for (size_t d = 0; d < del.size(); d++) {
    const int i = del[d];
    int g = -1;
    for (int k = 0; k < ng && g < 0; k++)
      if ((int)rows[NV * k] == tag[i]) g = k;
    g_of[d] = g;
    const double *r = &rows[NV * g];
    const std::vector<Site> &st = sites[g];
    const int n = st.size();
    const double ms = r[6] / n;
    double ic = 0.0;
    for (int k = 0; k < n; k++) ic += ms * (st[k].x * st[k].x + st[k].y * st[k].y + 0.5 * r_sphere_ * r_sphere_);
    const double ig = 0.5 * r[6] * r[7] * r[7];
    const double w1 = ig * r[5] / ic;
    spin[d] = w1;
    created += 0.5 * (ic * w1 * w1 - ig * r[5] * r[5]);
    for (int j = 0; j < nall; j++) {
      if (converting[tag[j]] || atom->map(tag[j]) != j) continue;
      double dx = x[j][0] - r[1], dy = x[j][1] - r[2], dz = 0.0;
      domain->minimum_image(dx, dy, dz);
      const double reach = r[7] + radius[j];
      if (dx * dx + dy * dy >= reach * reach) continue;
      created -= pair_energy(solid_type_, type[j], r[7], radius[j], sqrt(dx * dx + dy * dy));
      for (int k = 0; k < n; k++) {
        const double ex = dx - st[k].x, ey = dy - st[k].y;
        created += pair_energy(melt_type_, type[j], r_sphere_, radius[j], sqrt(ex * ex + ey * ey));
      }
    }
  }
  if (comm->me == 0)
    for (int a = 0; a < ng; a++)
      for (int b = a + 1; b < ng; b++) {
        const double *ra = &rows[NV * a], *rb = &rows[NV * b];
        double dx = rb[1] - ra[1], dy = rb[2] - ra[2], dz = 0.0;
        domain->minimum_image(dx, dy, dz);
        const double reach = ra[7] + rb[7];
        if (dx * dx + dy * dy >= reach * reach) continue;
        created -= pair_energy(solid_type_, solid_type_, ra[7], rb[7], sqrt(dx * dx + dy * dy));
        for (size_t ka = 0; ka < sites[a].size(); ka++)
          for (size_t kb = 0; kb < sites[b].size(); kb++) {
            const double ex = dx + sites[b][kb].x - sites[a][ka].x, ey = dy + sites[b][kb].y - sites[a][ka].y;
            created += pair_energy(melt_type_, melt_type_, r_sphere_, r_sphere_, sqrt(ex * ex + ey * ey));
          }
      }
  e_created_local_ += created;

  // the owners create the spheres, then delete the grains (from the highest index down:
  // each takes the last atom's place, and the grains all lie below the new spheres)
  for (size_t d = 0; d < del.size(); d++) {
    const int g = g_of[d];
    const double *r = &rows[NV * g];
    const std::vector<Site> &st = sites[g];
    const int n = st.size();
    const double ms = r[6] / n, w1 = spin[d];
    for (int k = 0; k < n; k++) {
      const double coord[3] = {r[1] + st[k].x, r[2] + st[k].y, 0.0};
      const double v[2] = {r[3] - w1 * st[k].y, r[4] + w1 * st[k].x};
      create_sphere(coord, first_tag[g] + k, (int)r[11] | melt_bit_, (tagint)r[10], v, w1, ms, (int)r[0], r[8] / n,
                    r[9] / n, r[12]);                  // the grain's mineral
    }
  }
  for (int d = (int)del.size() - 1; d >= 0; d--) {
    atom->avec->copy(atom->nlocal - 1, del[d], 1);
    atom->nlocal--;
  }
  int added = 0;
  for (int g = 0; g < ng; g++) added += sites[g].size() - 1;
  atom->natoms += added;
  n_converted_ += ng;
  atom->nghost = 0;
  atom->map_init();
  atom->map_set();
}

// 'clumps': the bodies whose melt fraction reached 1 become clusters, in place.  Each is
// the lattice of spacing s within its outline (the union of its spheres' discs as they lie
// now, each less the melt spheres' radius r_s; lattice_in_disc with discs), the sites' mean
// on the body's centre of mass; each sphere the body's mass / n, velocity V + w' x r and spin
// w' = L / I_cluster (V and L, the angular momentum about the centre, fix rigid's: the
// body's, not its spheres'); the heat of all its spheres shared equally, melt fraction 1;
// molecule id the body's.  Mass, momentum, angular momentum and heat are the body's to
// rounding; the kinetic energy changes by L^2 (1/I_cluster - 1/I_body) / 2 and the contacts'
// normal elastic energy by what the spheres' overlaps held against what the new ones hold
// (vector [4]).  A body's spheres may lie on several ranks: every rank learns every
// converting body's spheres (one gather); each site is created, and its new contacts
// counted, by the rank owning the sphere whose disc holds it (a sphere's ghosts cover the
// site's contacts); each sphere's old contacts are counted by its owner; the pairs among
// converting bodies once, on rank 0.  The owners delete the spheres, and every rank retires
// the bodies in fix rigid/clumps.
void FixMeltCluster::convert_clumps() {
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost, me = comm->me, nprocs = comm->nprocs;
  int *type = atom->type, *tag = atom->tag, *mol = atom->molecule;
  double **x = atom->x, *radius = atom->radius, *rmass = atom->rmass;
  const double *f = fix_f_->vector_atom, *q = fix_q_->vector_atom;
  const double *c = fix_c_ ? fix_c_->vector_atom : NULL;
  // the bodies to convert: every rank's molecule ids of molten spheres, the same list everywhere
  std::vector<int> mine_mol;
  for (int i = 0; i < nlocal; i++)
    if (type[i] == solid_type_ && f[i] >= 1.0 && rigid_->body_of(mol[i]) >= 0) mine_mol.push_back(mol[i]);
  std::vector<int> counts(nprocs), displs(nprocs);
  int n_mine = mine_mol.size(), total = 0;
  MPI_Allgather(&n_mine, 1, MPI_INT, &counts[0], 1, MPI_INT, world);
  for (int p = 0; p < nprocs; p++) {
    displs[p] = total;
    total += counts[p];
  }
  if (total == 0) return;
  std::vector<int> mols(total);
  MPI_Allgatherv(n_mine ? &mine_mol[0] : NULL, n_mine, MPI_INT, &mols[0], &counts[0], &displs[0], MPI_INT, world);
  std::sort(mols.begin(), mols.end());
  mols.erase(std::unique(mols.begin(), mols.end()), mols.end());
  const int nb = mols.size();
  std::map<int, int> slot;                      // molecule id -> index in mols
  for (int k = 0; k < nb; k++) slot[mols[k]] = k;
  std::vector<FixRigidClumps::Motion> mo(nb);
  for (int k = 0; k < nb; k++) mo[k] = rigid_->motion(rigid_->body_of(mols[k]));
  // every sphere of those bodies: tag, body slot, offset from the centre, radius, heat, mask, rank
  enum { TAG, SLOT, DX, DY, RAD, Q, C, MASK, RANK, NS };
  std::vector<double> rows_mine;
  std::vector<int> del;
  for (int i = 0; i < nlocal; i++) {
    std::map<int, int>::const_iterator it = slot.find(mol[i]);
    if (it == slot.end() || type[i] != solid_type_) continue;
    double dx = x[i][0] - mo[it->second].x, dy = x[i][1] - mo[it->second].y, dz = 0.0;
    domain->minimum_image(dx, dy, dz);
    const double row[NS] = {(double)tag[i], (double)it->second, dx, dy, radius[i], q[i], c ? c[i] : 0.0,
                            (double)atom->mask[i], (double)me};
    rows_mine.insert(rows_mine.end(), row, row + NS);
    del.push_back(i);
  }
  n_mine = rows_mine.size();
  MPI_Allgather(&n_mine, 1, MPI_INT, &counts[0], 1, MPI_INT, world);
  total = 0;
  for (int p = 0; p < nprocs; p++) {
    displs[p] = total;
    total += counts[p];
  }
  std::vector<double> rows(total);
  MPI_Allgatherv(n_mine ? &rows_mine[0] : NULL, n_mine, MPI_DOUBLE, &rows[0], &counts[0], &displs[0], MPI_DOUBLE,
                 world);
  const int ns = total / NS;
  std::vector<std::vector<int> > sph(nb);       // per body its spheres' rows, by tag
  std::vector<int> by_tag(ns);
  for (int r = 0; r < ns; r++) by_tag[r] = r;
  std::sort(by_tag.begin(), by_tag.end(), [&rows](int a, int b) { return rows[NS * a + TAG] < rows[NS * b + TAG]; });
  std::vector<char> converting(atom->map_tag_max + 2, 0);
  for (int k = 0; k < ns; k++) {
    const int r = by_tag[k];
    sph[(int)rows[NS * r + SLOT]].push_back(r);
    converting[(int)rows[NS * r + TAG]] = 1;
  }
  // per body: its sites (about the centre), each site's host sphere, the topology
  std::vector<std::vector<Site> > sites(nb);
  std::vector<std::vector<int> > host(nb);
  std::vector<int> first_tag(nb);
  std::vector<double> spin(nb), heat_q(nb), heat_c(nb);
  double created = 0.0;
  for (int b = 0; b < nb; b++) {
    std::vector<double> discs;
    for (size_t k = 0; k < sph[b].size(); k++) {
      const double *r = &rows[NS * sph[b][k]];
      discs.push_back(r[DX]);
      discs.push_back(r[DY]);
      discs.push_back(r[RAD]);
      heat_q[b] += r[Q];
      heat_c[b] += r[C];
    }
    std::vector<double> xy;
    std::vector<int> bl, tl;
    melt_lattice_discs(discs, spacing_, r_sphere_, xy, bl, tl);
    const int n = xy.size() / 2;
    if (n == 0) error->one(FLERR, "fix melt/cluster: a clump's outline holds no lattice site (spacing too large)");
    sites[b] = centred_sites(xy);
    host[b].assign(n, -1);
    for (int k = 0; k < n; k++) {
      for (size_t d = 0; d < discs.size() && host[b][k] < 0; d += 3)
        if (hypot(xy[2 * k] - discs[d], xy[2 * k + 1] - discs[d + 1]) <= discs[d + 2] - r_sphere_ + 1e-12 * spacing_)
          host[b][k] = sph[b][d / 3];
    }
    first_tag[b] = new_cluster(mols[b], n, bl, tl, heat_q[b] + heat_c[b], mo[b].mass, 0);
    const double ms = mo[b].mass / n;
    double ic = 0.0;
    for (int k = 0; k < n; k++)
      ic += ms * (sites[b][k].x * sites[b][k].x + sites[b][k].y * sites[b][k].y + 0.5 * r_sphere_ * r_sphere_);
    spin[b] = mo[b].lz / ic;
    if (me == 0) created += 0.5 * mo[b].lz * mo[b].lz * (1.0 / ic - 1.0 / mo[b].izz);
  }
  // the contacts' normal elastic energy: each sphere's owner, against every atom that stays,
  // the sphere's overlaps before, the sites it hosts after
  for (size_t d = 0; d < del.size(); d++) {
    const int i = del[d];
    const int b = slot[mol[i]];
    std::vector<int> hosted;
    int r_of_i = -1;
    for (size_t k = 0; k < sph[b].size(); k++)
      if ((int)rows[NS * sph[b][k] + TAG] == tag[i]) r_of_i = sph[b][k];
    for (size_t k = 0; k < sites[b].size(); k++)
      if (host[b][k] == r_of_i) hosted.push_back(k);
    for (int j = 0; j < nall; j++) {
      if (converting[tag[j]] || atom->map(tag[j]) != j) continue;
      double dx = x[j][0] - x[i][0], dy = x[j][1] - x[i][1], dz = 0.0;
      domain->minimum_image(dx, dy, dz);
      created -= pair_energy(solid_type_, type[j], radius[i], radius[j], sqrt(dx * dx + dy * dy));
      for (size_t h = 0; h < hosted.size(); h++) {
        const Site &st = sites[b][hosted[h]];
        double ex = x[j][0] - (mo[b].x + st.x), ey = x[j][1] - (mo[b].y + st.y), ez = 0.0;
        domain->minimum_image(ex, ey, ez);
        created += pair_energy(melt_type_, type[j], r_sphere_, radius[j], sqrt(ex * ex + ey * ey));
      }
    }
  }
  if (me == 0)
    for (int a = 0; a < nb; a++)
      for (int b = a + 1; b < nb; b++) {
        double ox = mo[b].x - mo[a].x, oy = mo[b].y - mo[a].y, oz = 0.0;   // centre a to centre b
        domain->minimum_image(ox, oy, oz);
        for (size_t ka = 0; ka < sph[a].size(); ka++)
          for (size_t kb = 0; kb < sph[b].size(); kb++) {
            const double *ra = &rows[NS * sph[a][ka]], *rb = &rows[NS * sph[b][kb]];
            const double ex = ox + rb[DX] - ra[DX], ey = oy + rb[DY] - ra[DY];
            created -= pair_energy(solid_type_, solid_type_, ra[RAD], rb[RAD], sqrt(ex * ex + ey * ey));
          }
        for (size_t ka = 0; ka < sites[a].size(); ka++)
          for (size_t kb = 0; kb < sites[b].size(); kb++) {
            const double ex = ox + sites[b][kb].x - sites[a][ka].x, ey = oy + sites[b][kb].y - sites[a][ka].y;
            created += pair_energy(melt_type_, melt_type_, r_sphere_, r_sphere_, sqrt(ex * ex + ey * ey));
          }
      }
  e_created_local_ += created;

  // the hosts' owners create the sites' spheres, then the owners delete the bodies' spheres
  // (from the highest index down: they all lie below the new ones)
  const int strip = rigid_->groupbit;
  for (int b = 0; b < nb; b++) {
    const int n = sites[b].size();
    const double ms = mo[b].mass / n, w1 = spin[b];
    for (int k = 0; k < n; k++) {
      const double *hr = &rows[NS * host[b][k]];
      if ((int)hr[RANK] != me) continue;
      const Site &st = sites[b][k];
      const double coord[3] = {mo[b].x + st.x, mo[b].y + st.y, 0.0};
      const double v[2] = {mo[b].vx - w1 * st.y, mo[b].vy + w1 * st.x};
      create_sphere(coord, first_tag[b] + k, ((int)hr[MASK] & ~strip) | melt_bit_ | integ_bit_, mo[b].image, v, w1,
                    ms, mols[b], heat_q[b] / n, heat_c[b] / n, 0.0);
    }
  }
  for (int d = (int)del.size() - 1; d >= 0; d--) {
    atom->avec->copy(atom->nlocal - 1, del[d], 1);
    atom->nlocal--;
  }
  int added = 0;
  for (int b = 0; b < nb; b++) added += sites[b].size() - sph[b].size();
  for (int b = 0; b < nb; b++) rigid_->retire(rigid_->body_of(mols[b]));
  atom->natoms += added;
  n_converted_ += nb;
  atom->nghost = 0;
  atom->map_init();
  atom->map_set();
}

// The topology as it is now (the file's clusters and the converted ones), the next free tag,
// the grains converted and the energy they created, in the restart file (rank 0 writes it).
void FixMeltCluster::write_restart(FILE *fp) {
  double created = 0.0;                  // every rank calls this: the sum over ranks first
  MPI_Allreduce(&e_created_local_, &created, 1, MPI_DOUBLE, MPI_SUM, world);
  if (comm->me != 0) return;
  std::vector<double> list;
  list.push_back(next_tag_);
  list.push_back(n_converted_);
  list.push_back(created);
  list.push_back(clusters_.size());
  for (size_t n = 0; n < clusters_.size(); n++) {
    const Cluster &cl = clusters_[n];
    list.push_back(cl.grain);
    list.push_back(cl.n_members);
    list.push_back(cl.n_bonds);
    list.push_back(cl.n_tris);
    for (int m = 0; m < cl.n_members; m++) list.push_back(members_[cl.first_member + m]);
    for (int b = 0; b < cl.n_bonds; b++) {
      const Bond &bd = bonds_[cl.first_bond + b];
      const double row[6] = {(double)bd.a, (double)bd.b, bd.r0, bd.k, bd.c0, bd.c};
      list.insert(list.end(), row, row + 6);
    }
    for (int t = 0; t < cl.n_tris; t++) {
      const Triangle &tr = tris_[cl.first_tri + t];
      const double row[5] = {(double)tr.a, (double)tr.b, (double)tr.c, tr.area0, tr.kappa};
      list.insert(list.end(), row, row + 5);
    }
  }
  int size = list.size() * sizeof(double);
  fwrite(&size, sizeof(int), 1, fp);
  fwrite(&list[0], sizeof(double), list.size(), fp);
}

void FixMeltCluster::restart(char *buf) {
  const double *list = reinterpret_cast<double *>(buf);
  size_t p = 0;
  next_tag_ = (int)list[p++];
  n_converted_ = list[p++];
  const double created = list[p++];
  e_created_local_ = comm->me == 0 ? created : 0.0;
  const int n = (int)list[p++];
  clusters_.clear();
  members_.clear();
  bonds_.clear();
  tris_.clear();
  max_members_ = 0;
  for (int c = 0; c < n; c++) {
    Cluster cl;
    cl.grain = (int)list[p++];
    cl.n_members = (int)list[p++];
    cl.n_bonds = (int)list[p++];
    cl.n_tris = (int)list[p++];
    cl.first_member = members_.size();
    cl.first_bond = bonds_.size();
    cl.first_tri = tris_.size();
    for (int m = 0; m < cl.n_members; m++) members_.push_back((int)list[p++]);
    for (int b = 0; b < cl.n_bonds; b++) {
      Bond bd = {(int)list[p], (int)list[p + 1], list[p + 2], list[p + 3], list[p + 5], list[p + 4], -1.0, 1.0};
      p += 6;
      bonds_.push_back(bd);
    }
    for (int t = 0; t < cl.n_tris; t++) {
      Triangle tr = {(int)list[p], (int)list[p + 1], (int)list[p + 2], list[p + 3], list[p + 4]};
      p += 5;
      tris_.push_back(tr);
    }
    add_cluster(cl);
  }
  index_.assign(members_.size(), -1);
}

namespace {
// the bonds (sites at distance s) and counter-clockwise triangles of a lattice's sites
void lattice_topology(const std::vector<double> &xy, double spacing, std::vector<int> &bonds, std::vector<int> &tris) {
  bonds.clear();
  tris.clear();
  const int m = xy.size() / 2;
  std::vector<char> near(m * m, 0);
  for (int a = 0; a < m; a++)
    for (int b = 0; b < m; b++) {
      const double d = hypot(xy[2 * a] - xy[2 * b], xy[2 * a + 1] - xy[2 * b + 1]);
      near[a * m + b] = a != b && fabs(d - spacing) < 1e-6 * spacing;
    }
  for (int a = 0; a < m; a++)
    for (int b = a + 1; b < m; b++)
      if (near[a * m + b]) {
        bonds.push_back(a);
        bonds.push_back(b);
      }
  for (size_t e = 0; e < bonds.size(); e += 2) {
    const int a = bonds[e], b = bonds[e + 1];
    for (int k = b + 1; k < m; k++)
      if (near[a * m + k] && near[b * m + k]) {
        const double cross = (xy[2 * b] - xy[2 * a]) * (xy[2 * k + 1] - xy[2 * a + 1]) -
                             (xy[2 * k] - xy[2 * a]) * (xy[2 * b + 1] - xy[2 * a + 1]);
        tris.push_back(a);
        tris.push_back(cross > 0 ? b : k);
        tris.push_back(cross > 0 ? k : b);
      }
  }
}
}  // namespace

void LAMMPS_NS::melt_lattice(double radius, double spacing, double inset, std::vector<double> &xy,
                  std::vector<int> &bonds, std::vector<int> &tris) {
  const double h = sqrt(3.0) / 2.0;
  const int n = (int)ceil(radius / spacing) + 1;
  xy.clear();
  for (int j = -n; j <= n; j++)                 // rows by y, then x: melt.py's order
    for (int i = -n - abs(j); i <= n + abs(j); i++) {
      const double px = (i + 0.5 * j) * spacing, py = j * spacing * h;
      if (sqrt(px * px + py * py) <= radius - inset + 1e-12 * spacing) {
        xy.push_back(px);
        xy.push_back(py);
      }
    }
  lattice_topology(xy, spacing, bonds, tris);
}

void LAMMPS_NS::melt_lattice_discs(const std::vector<double> &discs, double spacing, double inset,
                                   std::vector<double> &xy, std::vector<int> &bonds, std::vector<int> &tris) {
  const double h = sqrt(3.0) / 2.0;
  double extent = 0.0;
  for (size_t k = 0; k < discs.size(); k += 3) {
    const double e = hypot(discs[k], discs[k + 1]) + discs[k + 2];
    if (e > extent) extent = e;
  }
  const int n = (int)ceil(extent / spacing) + 1;
  xy.clear();
  for (int j = -n; j <= n; j++)                 // rows by y, then x: melt.py's order
    for (int i = -n - abs(j); i <= n + abs(j); i++) {
      const double px = (i + 0.5 * j) * spacing, py = j * spacing * h;
      bool in = false;
      for (size_t k = 0; k < discs.size() && !in; k += 3)
        in = hypot(px - discs[k], py - discs[k + 1]) <= discs[k + 2] - inset + 1e-12 * spacing;
      if (in) {
        xy.push_back(px);
        xy.push_back(py);
      }
    }
  lattice_topology(xy, spacing, bonds, tris);
}
