"""The dam-break surge front in Koshizuka-Oka's dimensionless variables."""

from __future__ import annotations

import math

import numpy as np

from sphkit.api.plugins import CaseInfo, Transform


class DamBreakFront(Transform):
    """Surge front z(t) to T = t sqrt(2 g / L), Z = z / L, with L the front position at the
    first finite sample (the initial column width as laid out) and g = |gravity_y| of the
    case (m/s^2). The same scaling as :func:`sphkit.reference.validation.dam_break_front`.
    A series with no finite sample is returned unchanged."""

    name = "dam_break_front"
    description = "dam-break front in Koshizuka-Oka variables T = t sqrt(2g/L), Z = z/L"
    citation = "Koshizuka & Oka (1996), Nucl. Sci. Eng. 123"

    @classmethod
    def apply(cls, x: np.ndarray, values: np.ndarray, case: CaseInfo
              ) -> tuple[np.ndarray, np.ndarray]:
        g = abs(float(case.config.get("gravity", (0.0, -9.81))[1]))
        values = np.asarray(values, dtype=float)
        finite = np.isfinite(values)
        if not finite.any():
            return np.asarray(x), values
        L = float(values[finite][0])
        return np.asarray(x, dtype=float) * math.sqrt(2.0 * g / L), values / L
