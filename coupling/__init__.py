"""gouge-melt coupling: reads LIGGGHTS output of a sheared gouge into an HDF5 store and
builds on it (analysis, grain networks).  SI units; quasi-2D slab convention (geometry.py)."""
