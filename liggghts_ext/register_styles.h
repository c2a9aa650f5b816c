#ifndef GOUGE_REGISTER_STYLES_H
#define GOUGE_REGISTER_STYLES_H
namespace LAMMPS_NS { class LAMMPS; }
namespace gouge {
/* Add the project's fix styles to LIGGGHTS' style table of this LAMMPS object. */
void register_styles(LAMMPS_NS::LAMMPS *lmp);
}
#endif
