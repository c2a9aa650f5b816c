/* gouge-melt: fix melt/cluster, the molten grains as soft bonded clusters of spheres.

   Each molten grain is a cluster of small spheres (a triangular lattice filling the grain's
   disc, built by coupling/melt.py), tied by Kelvin-Voigt bonds (a spring and a dashpot along
   the bond) and kept nearly incompressible by an area term on each lattice triangle.  The
   cluster topology (members, bonds, triangles and their coefficients) is read from a file
   and is the same on every rank.  With 'convert', a solid grain whose latent heat is paid
   (fix heat/friction's meltFraction reaches 1) becomes a cluster during the run: the
   topology grows on every rank alike.  See fix_melt_cluster.cpp for the syntax, the
   integration and the energy accounting.  GPL-2.0-or-later, like LIGGGHTS. */
#ifdef FIX_CLASS
FixStyle(melt/cluster,FixMeltCluster)
#else
#ifndef GOUGE_FIX_MELT_CLUSTER_H
#define GOUGE_FIX_MELT_CLUSTER_H

#include <string>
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
  void pre_exchange();
  void pre_force(int);
  void pre_neighbor();
  void post_force(int);
  void end_of_step();
  double compute_vector(int);
  void write_restart(FILE *);
  void restart(char *);
  // the melt type the conversions create (LIGGGHTS sizes its contact tables by the largest
  // type present or declared by a fix, as fix insert does)
  int max_type() { return convert_ ? melt_type_ : 0; }
  // the ghost cut-off the clusters need on several ranks (Comm::setup asks every fix)
  double extend_cut_ghost();
  double memory_usage();
  int pack_comm(int, int *, double *, int, int *);
  void unpack_comm(int, int, double *);
  int pack_reverse_comm(int, int, double *);
  void unpack_reverse_comm(int, int *, double *);
  // This step's velocity change by the dashpots, (dv_x, dv_y) per atom, local and ghost
  // (0 for atoms of no cluster): fix heat/friction needs it for the contacts' elastic
  // storage (the drift before the dashpot update used the velocities before it).
  const double *dashpot_dv() const { return dash_; }
  // 'thermal' or 'convert': the spheres carry their grain's true mass (conduction may run)
  bool thermal() const { return thermal_; }
  // the number of clusters, the same on every rank (0: no melt sphere exists)
  int cluster_count() const { return (int)clusters_.size(); }

 private:
  // member indices in the cluster; decay = exp(-c h / mu) of the last half step h it was
  // used with (the masses never change, so it is computed once per step size)
  struct Bond { int a, b; double r0, k, c, c0, h, decay; };   // c0: the dashpot at eta_ref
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
  void add_cluster(const Cluster &cl);

  // 'thermal': the spheres carry their grain's true mass (heat capacity m c_p), and each
  // cluster is one thermal node: its heat is shared equally among its spheres every step
  bool thermal_;
  class FixPropertyAtom *fix_c_;     // per-atom heat conducted (J), "conductedHeat", or NULL
  class FixHeatFriction *heat_;
  void equalize_heat();

  // 'convert <solid type> <melt group> <spacing> <sphere radius> <k> <c> <kappa> every <N>'
  bool convert_;
  int solid_type_, melt_type_, melt_bit_, convert_every_;
  double spacing_, r_sphere_, k_new_, c_new_, kappa_new_;
  int next_tag_;                     // first tag free for new spheres (same on every rank)
  bool pending_;                     // a grain is ready: convert at the next pre_exchange
  double n_converted_;               // grains converted so far (same on every rank)
  double e_created_local_;           // kinetic + contact elastic energy the conversions changed (J)
  class FixPropertyAtom *fix_f_;     // "meltFraction"
  // 'clumps <fix rigid/clumps id> <group>': the solid grains are that fix's bodies; a body
  // whose melt fraction reaches 1 becomes one cluster (the lattice in its outline), its
  // spheres deleted and the body retired; the new spheres leave the fix's group and join
  // <group> (their integration)
  std::string rigid_id_;
  class FixRigidClumps *rigid_;
  int integ_bit_;
  void convert_clumps();
  int new_cluster(int grain, int n, const std::vector<int> &bl, const std::vector<int> &tl, double h, double m,
                  int mineral);
  void create_sphere(const double *coord, int tag, int mask, tagint image, const double *v, double w, double ms,
                     int mol, double q, double c, double mineral);
  double pair_energy(int ti, int tj, double ri, double rj, double d) const;   // Hertz energy of an overlap
  std::vector<double> young_, poisson_;

  // 'vft <A> <B> <C K> <eta_ref Pa s> every <N>': a cluster's dashpots c = c0 eta(T) / eta_ref
  // with log10 eta = A + B / (T - C), T the cluster's temperature (fix heat/friction's)
  bool vft_;
  double vft_a_, vft_b_, vft_c_, eta_ref_, t_floor_;
  int vft_every_;
  double log_eta_sum_local_, mass_local_;      // mass-weighted log10 eta of the clusters, last update
  bool in_setup_;
  void update_viscosity();

  // this step's clusters whose anchor this rank owns, and their members' atom indices
  // (local, or the ghost image closest to the anchor)
  std::vector<int> mine_;
  std::vector<int> index_;           // per member of members_, -1 if not mine
  void find_members();
  // atom indices change only when LIGGGHTS reneighbours (exchange, sort, borders; a
  // conversion or a rebalance happens then too): pre_neighbor marks them stale, and
  // pre_force finds the members again only then
  bool members_stale_;
  // per bond: dx, dy, r, the unit vector and the reduced mass at this step's positions,
  // computed once by pre_force for both of its sweeps and for post_force (the positions do
  // not change between them)
  static const int GEO = 6;
  std::vector<double> geo_;
  bool geo_valid_;
  void measure_bonds();
  // Domain::minimum_image of an in-plane separation, LIGGGHTS' own rule inlined (the bonds and
  // triangles call it every step; a 2D box is orthogonal, checked in init)
  inline void min_image(double &dx, double &dy) const;

  class FixPropertyAtom *fix_q_;     // per-atom heat received (J), "frictionHeat"
  int nmax_;
  double *buf_;                      // per atom (local and ghost): increments to send back
  double *dash_;                     // per atom (local and ghost): dashpot dv this step (2)
  int reverse_mode_;                 // what buf_ holds: 4 = dv (3) and heat, 3 = force, 2 = heat
  int comm_mode_;                    // what pack_comm sends: 0 = v and dash_, 1 = heat
  void grow();
  void send_back(int width);

  double q_dashpot_local_;           // heat the dashpots gave on this rank since the start (J)
  double e_bond_local_;              // elastic energy of the bond springs (J), last post_force
  double e_area_local_;              // energy of the area terms (J), last post_force
};

// The sites of a triangular lattice of spacing s centred on the grain's centre within
// R - inset (coupling/melt.py's lattice_in_disc, same order), its bonds at distance s and its
// triangles, counter-clockwise.
void melt_lattice(double radius, double spacing, double inset, std::vector<double> &xy,
                  std::vector<int> &bonds, std::vector<int> &tris);
// The same lattice centred on a clump's centroid within the union of its discs (centre x, y
// and radius about the centroid, three numbers per disc), each less the inset
// (lattice_in_disc with discs), before its spheres' mean is put on the centroid.
void melt_lattice_discs(const std::vector<double> &discs, double spacing, double inset, std::vector<double> &xy,
                        std::vector<int> &bonds, std::vector<int> &tris);

}  // namespace LAMMPS_NS

#endif
#endif
