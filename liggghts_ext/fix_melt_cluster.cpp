/* gouge-melt: fix melt/cluster (see fix_melt_cluster.h).

   Syntax:  fix ID group melt/cluster file <topology file>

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
#include <fstream>
#include <sstream>
#include <string>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_property_atom.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

FixMeltCluster::FixMeltCluster(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), max_members_(0), fix_q_(NULL), nmax_(0), buf_(NULL), dash_(NULL), reverse_mode_(3),
      q_dashpot_local_(0.0), e_bond_local_(0.0), e_area_local_(0.0) {
  if (narg != 5 || strcmp(arg[3], "file") != 0)
    error->all(FLERR, "fix melt/cluster: expected 'fix ID group melt/cluster file <topology file>'");
  if (!atom->radius_flag || !atom->rmass_flag)
    error->all(FLERR, "fix melt/cluster needs atom_style granular (per-atom masses)");
  if (atom->map_style == 0)
    error->all(FLERR, "fix melt/cluster needs 'atom_modify map array' (it finds members by tag)");
  read_topology(arg[4]);
  vector_flag = 1;
  size_vector = 3;
  global_freq = 1;
  extvector = 1;
  comm_forward = 5;
  comm_reverse = 4;
}

FixMeltCluster::~FixMeltCluster() {
  memory->destroy(buf_);
  memory->destroy(dash_);
}

int FixMeltCluster::setmask() { return PRE_FORCE | POST_FORCE; }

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
    if (cl.n_members > max_members_) max_members_ = cl.n_members;
    clusters_.push_back(cl);
  }
  index_.assign(members_.size(), -1);
}

void FixMeltCluster::init() {
  if (force->newton_pair)
    error->all(FLERR, "fix melt/cluster needs newton off (as fix heat/friction)");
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
}

void FixMeltCluster::setup(int vflag) {
  find_members();
  grow();
  for (int i = 0; i < 2 * nmax_; i++) dash_[i] = 0.0;     // no dashpot update before step 1
  post_force(vflag);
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

// Sum the ghosts' increments in buf_ (width values per atom) into their owners' entries.
void FixMeltCluster::send_back(int width) {
  reverse_mode_ = width;
  comm->reverse_comm_fix(this);
}

void FixMeltCluster::pre_force(int) {
  find_members();
  grow();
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
  for (size_t n = 0; n < mine_.size(); n++) {
    const Cluster &cl = clusters_[mine_[n]];
    const int *idx = &index_[cl.first_member];
    for (int m = 0; m < cl.n_members; m++) {
      vel[2 * m] = v[idx[m]][0];
      vel[2 * m + 1] = v[idx[m]][1];
      heat[m] = 0.0;
    }
    Bond *bonds = &bonds_[cl.first_bond];
    for (int sweep = 0; sweep < 2; sweep++) {
      for (int k = 0; k < cl.n_bonds; k++) {
        Bond &b = bonds[sweep == 0 ? k : cl.n_bonds - 1 - k];
        if (b.c == 0.0) continue;
        const int ia = idx[b.a], ib = idx[b.b];
        double dx = x[ia][0] - x[ib][0], dy = x[ia][1] - x[ib][1], dz = 0.0;
        domain->minimum_image(dx, dy, dz);
        const double r = sqrt(dx * dx + dy * dy);
        const double ex = dx / r, ey = dy / r;
        double *va = &vel[2 * b.a], *vb = &vel[2 * b.b];
        const double u = (va[0] - vb[0]) * ex + (va[1] - vb[1]) * ey;
        const double ma = mass[ia], mb = mass[ib], mu = ma * mb / (ma + mb);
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
      double dx = x[ia][0] - x[ib][0], dy = x[ia][1] - x[ib][1], dz = 0.0;
      domain->minimum_image(dx, dy, dz);
      const double r = sqrt(dx * dx + dy * dy);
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
      double e1x = xb[0] - xa[0], e1y = xb[1] - xa[1], e1z = 0.0;
      double e2x = xc[0] - xa[0], e2y = xc[1] - xa[1], e2z = 0.0;
      domain->minimum_image(e1x, e1y, e1z);
      domain->minimum_image(e2x, e2y, e2z);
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
}

int FixMeltCluster::pack_comm(int n, int *list, double *buf, int, int *) {
  double **v = atom->v;
  int m = 0;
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
  const double values[3] = {q_dashpot_local_, e_bond_local_, e_area_local_};
  double all = 0.0;
  MPI_Allreduce(const_cast<double *>(&values[n]), &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

double FixMeltCluster::memory_usage() {
  return 4.0 * sizeof(double) * nmax_ + sizeof(int) * 2.0 * members_.size() +
         sizeof(Bond) * bonds_.size() + sizeof(Triangle) * tris_.size();
}
