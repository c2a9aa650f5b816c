# Builds build/gouge-liggghts: LIGGGHTS (Debian's libliggghts) with the project's fixes and
# compiled pair gran variants.  -fvisibility-inlines-hidden keeps this program's copies of
# LIGGGHTS' inline template code its own (the library keeps its own).
CXX      ?= mpicxx
CXXFLAGS ?= -O2 -std=c++11 -Wall -Wno-unused-variable -Wno-unused-but-set-variable -Wno-maybe-uninitialized
INC      := -isystem styles -isystem /usr/include/liggghts
OUT      := ../build/gouge-liggghts
SRC      := main.cpp register_styles.cpp fix_heat_friction.cpp fix_melt_cluster.cpp fix_clump_resume.cpp fix_rigid_clumps.cpp fix_balance_slabs.cpp pair_gran_heat.cpp
HDR      := fix_heat_friction.h fix_melt_cluster.h fix_clump_resume.h fix_rigid_clumps.h fix_balance_slabs.h register_styles.h pair_gran_heat.h $(wildcard styles/*.h)

$(OUT): $(SRC) $(HDR)
	@mkdir -p ../build
	mpicxx $(CXXFLAGS) -fvisibility-inlines-hidden $(INC) $(SRC) -o $@.tmp -lliggghts && mv -f $@.tmp $@
