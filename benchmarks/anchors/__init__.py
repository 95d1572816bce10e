"""Side-by-side benchmarks of sphkit against anchor codes (PySPH 1.0b2): the load
accounting, the two workers, the pairing and report logic, and the docs page generator.
``benchmarks/bench_anchors.py`` is the command."""
