"""Post-processing of run files: ParaView export (:mod:`sphkit.post.vtk`), particle snapshots
(:mod:`sphkit.post.snapshots`) and animations (:mod:`sphkit.post.animation`).

Every function here reads a run through :func:`sphkit.post.reader.open_run_lazy`, one frame
at a time, so memory stays bounded by one frame of particle fields whatever the run's length.
"""
