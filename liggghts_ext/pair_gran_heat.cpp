/* gouge-melt: the project's own compiled variants of LIGGGHTS' pair gran.

   Each is LIGGGHTS' Granular<> pair loop over a ContactModel of fixed sub-models (the
   same templates LIGGGHTS' whitelisted variants are built from), with one addition: once
   a contact's forces are final (endSurfacesIntersect), they go to fix heat/friction when
   that fix exists.  The mechanics are LIGGGHTS' own, operation for operation.

   Debian's libliggghts has no compiled variant of hertz + history + epsd2: it runs that
   combination through its generic, virtual-call model ("not located in any whitelist ...
   up to 20 %").  Registering ours under the same hash in the public style factory
   (LIGGGHTS::PairStyles::Factory) makes `pair_style gran model hertz tangential history
   rolling_friction epsd2` use it, with or without the fix.  GPL-2.0-or-later. */
#include <iostream>
#include <sstream>
#include <vector>

#include "fix_insert_stream.h"   // pair_gran_base.h uses FixInsertStream without including it
#include "contact_models.h"
#include "pair_gran_base.h"
#include "modify.h"

#include "fix_heat_friction.h"
#include "pair_gran_heat.h"

namespace LIGGGHTS {
namespace ContactModels {

template <typename Style>
class HeatContactModel : public ContactModel<Style> {
  typedef ContactModel<Style> Base;
  LAMMPS_NS::LAMMPS *lmp_;
  LAMMPS_NS::FixHeatFriction *heat_;   // this pass's fix, or NULL

 public:
  HeatContactModel(LAMMPS_NS::LAMMPS *lmp, IContactHistorySetup *hsetup, bool is_wall, const int64_t hash)
      : Base(lmp, hsetup, is_wall, hash), lmp_(lmp), heat_(NULL) {}

  inline void beginPass(SurfacesIntersectData &sd, ForceData &fi, ForceData &fj) {
    Base::beginPass(sd, fi, fj);
    LAMMPS_NS::FixHeatFriction *fix =
        static_cast<LAMMPS_NS::FixHeatFriction *>(lmp_->modify->find_fix_style_strict("heat/friction", 0));
    // under fix rigid, the ghosts' body masses as their owners hold them (LIGGGHTS truncates them)
    if (fix) fix->repair_rigid_ghost_masses();
    // a pass that moves the contacts on (not the set-up pass, not a re-evaluation)
    heat_ = (sd.computeflag && sd.shearupdate) ? fix : NULL;
  }

  inline __attribute__((always_inline)) void endSurfacesIntersect(SurfacesIntersectData &sd, LAMMPS_NS::TriMesh *mesh, ForceData &fi,
                                   ForceData &fj) {
    Base::endSurfacesIntersect(sd, mesh, fi, fj);
    if (heat_) heat_->contact(sd, fi, fj);
  }
};

}  // namespace ContactModels
}  // namespace LIGGGHTS

namespace {

using namespace LIGGGHTS;
using namespace LIGGGHTS::ContactModels;

std::vector<int64_t> &variants() {
  static std::vector<int64_t> v;
  return v;
}

template <typename T>
PairStyles::IGranularPairStyle *create(LAMMPS_NS::LAMMPS *lmp, LAMMPS_NS::PairGran *parent, const int64_t hash) {
  return new T(lmp, parent, hash);
}

template <int ROLLING>
void add() {
  typedef GranStyle<HERTZ, TANGENTIAL_HISTORY, COHESION_OFF, ROLLING, SURFACE_DEFAULT> Style;
  typedef PairStyles::Granular<HeatContactModel<Style> > Type;
  // LIGGGHTS may hold a variant of its own under the same hash (it prints a collision
  // warning on std::cerr and takes the new one, which is what is wanted here)
  const int64_t hash = Style::HASHCODE;   // a value (the static member has no definition)
  std::stringstream quiet;
  std::streambuf *err = std::cerr.rdbuf(quiet.rdbuf());
  PairStyles::Factory::instance().addStyle("gran", hash, &create<Type>);
  std::cerr.rdbuf(err);
  variants().push_back(hash);
}

}  // namespace

void gouge::register_pair_variants() {
  if (!variants().empty()) return;
  add<ROLLING_EPSD2>();
  add<ROLLING_OFF>();
}

bool gouge::has_heat_variant(int64_t hash) {
  for (size_t k = 0; k < variants().size(); k++)
    if (variants()[k] == hash) return true;
  return false;
}

bool gouge::heat_variant_has_rolling(int64_t hash) {
  return hash == (int64_t)GranStyle<HERTZ, TANGENTIAL_HISTORY, COHESION_OFF, ROLLING_EPSD2,
                                    SURFACE_DEFAULT>::HASHCODE;
}

const char *gouge::heat_variants_description() {
  return "model hertz, tangential history, rolling_friction epsd2 or off, no cohesion, surface default";
}
