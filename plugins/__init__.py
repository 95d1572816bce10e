"""sphkit's built-in plugins, registered through the ``sphkit`` entry-point group exactly
like a third-party package (see pyproject.toml)."""
