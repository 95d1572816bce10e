"""Studies: cases of one base config side by side. The study file's model
(:mod:`~sphkit.study.spec`), running and merging cases (:mod:`~sphkit.study.compare`) and
their plots (:mod:`~sphkit.study.plots`).
"""
