"""The one registration hook (pluggy).

A plugin module implements ``sphkit_register`` and adds its plugin classes, of any kind, to
the registry it is given; the registry dispatches on each class's ``kind``::

    from sphkit.api import hookimpl

    @hookimpl
    def sphkit_register(registry):
        registry.add(MyRheology)
        registry.add(MyKernel)

The module is found through an entry point in the ``sphkit`` group of its distribution
(``[project.entry-points.sphkit]`` in pyproject.toml), the same path the built-ins take.
"""

from __future__ import annotations

from typing import Protocol

import pluggy

PROJECT = "sphkit"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


class PluginRegistry(Protocol):
    """What a registration hook may do with the registry it is handed."""

    def add(self, cls: type) -> None:
        """Register one plugin class (its ``kind`` says which)."""


@hookspec
def sphkit_register(registry: PluginRegistry) -> None:
    """Add plugin classes (subclasses of the :mod:`sphkit.api.plugins` bases) to ``registry``."""


HOOKS = ("sphkit_register",)
