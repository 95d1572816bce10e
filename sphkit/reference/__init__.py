"""What runs are compared with: exact and semi-analytic solutions
(:mod:`~sphkit.reference.analytic`), shipped measurements (:mod:`~sphkit.reference.data`),
agreement statistics (:mod:`~sphkit.reference.metrics`) and the comparisons of runs with the
shipped data (:mod:`~sphkit.reference.validation`).
"""
