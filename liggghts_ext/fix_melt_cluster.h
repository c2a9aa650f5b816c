/* gouge-melt: fix melt/cluster, the molten grains as soft bonded clusters of spheres.

   Each molten grain is a cluster of small spheres (a triangular lattice filling the grain's
   disc, built by coupling/melt.py), tied by Kelvin-Voigt bonds (a spring and a dashpot along
   the bond) and kept nearly incompressible by an area term on each lattice triangle.  The
   cluster topology (members, bonds, triangles and their coefficients) is read from a file
   and is the same on every rank; it never changes.  See fix_melt_cluster.cpp for the
   syntax, the integration and the energy accounting.  GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(melt/cluster,FixMeltCluster)
#else
#ifndef GOUGE_FIX_MELT_CLUSTER_H
#define GOUGE_FIX_MELT_CLUSTER_H

#include <vector>

#include "fix.h"

namespace LAMMPS_NS {

class FixMeltCluster : public Fix {
 public:
  FixMeltCluster(class LAMMPS *, int, char **);
  ~FixMeltCluster();
  int setmask();
  void init();
  void setup(int);
  void pre_force(int);
  void post_force(int);
  double compute_vector(int);
  double memory_usage();
  int pack_comm(int, int *, double *, int, int *);
  void unpack_comm(int, int, double *);
  int pack_reverse_comm(int, int, double *);
  void unpack_reverse_comm(int, int *, double *);
  // This step's velocity change by the dashpots, (dv_x, dv_y) per atom, local and ghost
  // (0 for atoms of no cluster): fix heat/friction needs it for the contacts' elastic
  // storage (the drift before the dashpot update used the velocities before it).
  const double *dashpot_dv() const { return dash_; }

 private:
  // member indices in the cluster; decay = exp(-c h / mu) of the last half step h it was
  // used with (the masses never change, so it is computed once per step size)
  struct Bond { int a, b; double r0, k, c, h, decay; };
  struct Triangle { int a, b, c; double area0, kappa; };    // counter-clockwise at rest
  struct Cluster {
    int grain;                       // id of the grain it stands for
    int first_member, n_members;     // into members_ (members_[first_member] is the anchor)
    int first_bond, n_bonds;         // into bonds_
    int first_tri, n_tris;           // into tris_
  };
  std::vector<Cluster> clusters_;
  std::vector<int> members_;         // atom tags
  std::vector<Bond> bonds_;
  std::vector<Triangle> tris_;
  int max_members_;
  void read_topology(const char *path);

  // this step's clusters whose anchor this rank owns, and their members' atom indices
  // (local, or the ghost image closest to the anchor)
  std::vector<int> mine_;
  std::vector<int> index_;           // per member of members_, -1 if not mine
  void find_members();

  class FixPropertyAtom *fix_q_;     // per-atom heat received (J), "frictionHeat"
  int nmax_;
  double *buf_;                      // per atom (local and ghost): increments to send back
  double *dash_;                     // per atom (local and ghost): dashpot dv this step (2)
  int reverse_mode_;                 // what buf_ holds: 4 = dv (3) and heat, 3 = force
  void grow();
  void send_back(int width);

  double q_dashpot_local_;           // heat the dashpots gave on this rank since the start (J)
  double e_bond_local_;              // elastic energy of the bond springs (J), last post_force
  double e_area_local_;              // energy of the area terms (J), last post_force
};

}  // namespace LAMMPS_NS

#endif
#endif
