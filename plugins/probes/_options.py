"""Option types shared by the built-in probes: a position, a particle field name."""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, Field

from sphkit.api.probes import PROBE_FIELDS

Position = tuple[Annotated[float, Field(allow_inf_nan=False)],
                 Annotated[float, Field(allow_inf_nan=False)]]
"""An (x, y) position in m."""


def _known_field(name: str) -> str:
    if name not in PROBE_FIELDS:
        valid = ", ".join(f"{k} ({u}, {m})" for k, (u, m) in PROBE_FIELDS.items())
        raise ValueError(f"unknown particle field; valid: {valid}")
    return name


FieldName = Annotated[str, AfterValidator(_known_field)]
"""The output name of a particle field (``p``, ``rho``, ``u``, ``v``, ``mu``, ``shear_rate``)."""


def field_description(default_use: str) -> str:
    """The description of a probe's ``field`` option."""
    return (f"particle field sampled, by output name: {', '.join(PROBE_FIELDS)} ({default_use}; "
            "mu and shear_rate only in runs that compute them)")
