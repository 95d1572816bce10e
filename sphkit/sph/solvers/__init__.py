"""Sparse linear solvers for pressure Poisson equations: aggregation multigrid
(:mod:`~sphkit.sph.solvers.amg`) and compiled Krylov iterations (:mod:`~sphkit.sph.solvers.krylov`).
"""
