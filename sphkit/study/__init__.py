"""Studies: cases of one base config side by side, split by concern: the study file's model
(:mod:`~sphkit.study.spec`), running the cases and the :func:`compare` entry point
(:mod:`~sphkit.study.execution`, with :mod:`~sphkit.study.result` for what a case returns),
merging them on a ``case`` dimension and the study file (:mod:`~sphkit.study.merge`), scoring
against references (:mod:`~sphkit.study.scoring`, named exact solutions in
:mod:`~sphkit.study.exact`), the speed/accuracy trade (:mod:`~sphkit.study.trade`) and the
plots (:mod:`~sphkit.study.plots`).
"""
