"""The example configs, shipped as package data of ``sphkit.examples``: pyproject.toml maps this
folder to that package, so ``sphkit examples`` copies these very files out of an installed
sphkit (see sphkit/engine/examples.py). ``plugins/`` is a separate package, not shipped."""
