"""The engine: validated configs (:mod:`~sphkit.engine.config`), the plugin registry
(:mod:`~sphkit.engine.registry`), assembly of a simulation and its plan from the plugins'
declarations (:mod:`~sphkit.engine.assembly`), the body stage (:mod:`~sphkit.engine.bodies`),
the time loop with its health checks (:mod:`~sphkit.engine.runner`) and the netCDF output
(:mod:`~sphkit.engine.output`). It knows no physics: every formula comes from a plugin or from
:mod:`sphkit.sph`.
"""
