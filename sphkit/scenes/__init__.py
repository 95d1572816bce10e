"""Helpers for scene plugins: square-lattice layouts of rectangles, polygons and walls
(:mod:`~sphkit.scenes.lattice`) and ready-made probes (:mod:`~sphkit.scenes.probes`: front
position, column height, surface elevation, kinetic energy, pressure points).
"""
