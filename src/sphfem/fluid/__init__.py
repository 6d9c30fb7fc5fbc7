"""Weakly-compressible SPH for the liquid (docs/method.md section 2).

The pieces stay small and separate, as in PySPH: the kernel, the neighbour
search, the mirror-particle walls, the equation of state and the pairwise
rate equations. `sphfem.fluid.solver` combines them into one rate evaluation.
Nothing here knows about the solid or about output.
"""
