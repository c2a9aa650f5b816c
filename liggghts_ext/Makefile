# Builds build/gouge-liggghts: LIGGGHTS (Debian's libliggghts) with the project's fixes and
# compiled pair gran variants.  -fvisibility-inlines-hidden keeps this program's copies of
# LIGGGHTS' inline template code its own (the library keeps its own).
#
# Speed (issue 9, make bench-dem): the pair loop (LIGGGHTS' Granular<> templates, the contact
# models and fix heat/friction's hook, all inlined into it: INLINE lets GCC take the whole
# contact model in) at -O3, profile-guided when TRAIN is given (the top Makefile gives it): a
# first build with -fprofile-generate runs the behaviour stamps' canonical runs ($(TRAIN)
# <binary>: dry, melt, inrun, flash, clumps, flashc; about 20 s), the second build uses their
# counts.  None of these options changes a floating-point operation (no -ffast-math, no
# -march: no FMA contraction; -fno-math-errno only drops sqrt's errno branch), so every run is
# the same to the last bit as at -O2: the behaviour stamps and the test against Debian's
# liggghts check it.  Without TRAIN, or if the training fails, the -O3 build without profile.
CXX      ?= mpicxx
CXXFLAGS ?= -O3 -fno-math-errno -std=c++11 -Wall -Wno-unused-variable -Wno-unused-but-set-variable -Wno-maybe-uninitialized
INLINE   := -finline-limit=10000 --param large-function-growth=10000 --param inline-unit-growth=10000
INC      := -isystem styles -isystem /usr/include/liggghts
OUT      := ../build/gouge-liggghts
PGODIR   := $(abspath ../build/pgo)
SRC      := main.cpp register_styles.cpp fix_heat_friction.cpp fix_melt_cluster.cpp fix_clump_resume.cpp fix_rigid_clumps.cpp fix_balance_slabs.cpp pair_gran_heat.cpp
HDR      := fix_heat_friction.h fix_melt_cluster.h fix_clump_resume.h fix_rigid_clumps.h fix_balance_slabs.h register_styles.h pair_gran_heat.h $(wildcard styles/*.h)
BUILD     = mpicxx $(CXXFLAGS) $(INLINE) -fvisibility-inlines-hidden $(INC) $(SRC) -o $@.tmp -lliggghts

$(OUT): $(SRC) $(HDR)
	@mkdir -p ../build
ifneq ($(strip $(TRAIN)),)
	rm -rf $(PGODIR)
	$(BUILD) -fprofile-generate -fprofile-dir=$(PGODIR) -fprofile-update=single
	@if ( $(TRAIN) $(abspath $@.tmp) ); then \
	  echo "$(BUILD) -fprofile-use -fprofile-dir=$(PGODIR) -Wno-missing-profile"; \
	  $(BUILD) -fprofile-use -fprofile-dir=$(PGODIR) -Wno-missing-profile; \
	else \
	  echo "liggghts_ext: the training runs failed (above): building without a profile"; \
	  $(BUILD); \
	fi
	rm -rf $(PGODIR)
else
	$(BUILD)
endif
	mv -f $@.tmp $@
