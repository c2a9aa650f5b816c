/* gouge-melt: compiled pair gran variants that hand each contact to fix heat/friction.
   GPL-2.0-or-later, like LIGGGHTS. */
#ifndef GOUGE_PAIR_GRAN_HEAT_H
#define GOUGE_PAIR_GRAN_HEAT_H

#include <stdint.h>

namespace gouge {

// Adds the project's variants to LIGGGHTS' pair style factory (before any input is read).
void register_pair_variants();
// Whether a pair gran contact-model hash is one of them.
bool has_heat_variant(int64_t hash);
// Whether that variant has the epsd2 rolling resistance.
bool heat_variant_has_rolling(int64_t hash);
// The model combinations they cover, for error messages.
const char *heat_variants_description();

}  // namespace gouge

#endif
