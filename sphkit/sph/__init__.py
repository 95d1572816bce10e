"""SPH numerics shared by every scheme: the kernel operators that inline a kernel plugin into
compiled loops (:mod:`~sphkit.sph.kernel_ops`), the cell-list Verlet neighbour search
(:mod:`~sphkit.sph.neighbors`), the viscosity stage (:mod:`~sphkit.sph.viscosity`), the numba
settings (:mod:`~sphkit.sph.jit`) and sparse solvers (:mod:`~sphkit.sph.solvers`). Imports
:mod:`sphkit.api` and nothing above it.
"""
