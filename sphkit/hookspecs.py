"""pluggy hook specifications, one per plugin kind.

Each hook receives a :class:`sphkit.registry.Registry` and adds plugin classes to it::

    @sphkit.hookimpl
    def sphkit_register_rheologies(registry):
        registry.add(MyRheology)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.registry import Registry

PROJECT = "sphkit"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def sphkit_register_kernels(registry: Registry) -> None:
    """Add :class:`sphkit.interfaces.Kernel` subclasses to ``registry``."""


@hookspec
def sphkit_register_rheologies(registry: Registry) -> None:
    """Add :class:`sphkit.interfaces.Rheology` subclasses to ``registry``."""


@hookspec
def sphkit_register_schemes(registry: Registry) -> None:
    """Add :class:`sphkit.interfaces.Scheme` subclasses to ``registry``."""


@hookspec
def sphkit_register_boundaries(registry: Registry) -> None:
    """Add :class:`sphkit.interfaces.Boundary` subclasses to ``registry``."""


@hookspec
def sphkit_register_bodies(registry: Registry) -> None:
    """Add :class:`sphkit.interfaces.Body` subclasses to ``registry``."""


@hookspec
def sphkit_register_scenes(registry: Registry) -> None:
    """Add :class:`sphkit.interfaces.Scene` subclasses to ``registry``."""


HOOKS_BY_KIND = {
    "kernel": "sphkit_register_kernels",
    "rheology": "sphkit_register_rheologies",
    "scheme": "sphkit_register_schemes",
    "boundary": "sphkit_register_boundaries",
    "body": "sphkit_register_bodies",
    "scene": "sphkit_register_scenes",
}
