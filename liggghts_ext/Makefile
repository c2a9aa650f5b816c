# Builds build/gouge-liggghts: LIGGGHTS (Debian's libliggghts) with the project's fixes.
CXX      ?= mpicxx
CXXFLAGS ?= -O2 -std=c++11 -Wall -Wno-unused-variable -Wno-unused-but-set-variable
INC      := -I/usr/include/liggghts
OUT      := ../build/gouge-liggghts
SRC      := main.cpp register_styles.cpp fix_heat_friction.cpp

$(OUT): $(SRC) fix_heat_friction.h register_styles.h
	@mkdir -p ../build
	mpicxx $(CXXFLAGS) $(INC) $(SRC) -o $@.tmp -lliggghts && mv -f $@.tmp $@
