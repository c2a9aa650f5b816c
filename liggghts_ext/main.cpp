/* gouge-melt: LIGGGHTS with the project's own fix styles.  Same command line as liggghts.
   GPL-2.0-or-later, like LIGGGHTS. */
#include <mpi.h>

#include "input.h"
#include "lammps.h"
#include "register_styles.h"

using namespace LAMMPS_NS;

int main(int argc, char **argv) {
  MPI_Init(&argc, &argv);
  LAMMPS *lmp = new LAMMPS(argc, argv, MPI_COMM_WORLD);
  gouge::register_styles(lmp);
  lmp->input->file();
  delete lmp;
  MPI_Finalize();
  return 0;
}
