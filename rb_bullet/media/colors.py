"""Explanatory colors, engine-free: a robot's recruit value or sensed force as a color.

Units: forces in sphere weights; colors RGBA in 0..1.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..core.checks import number

#: Color of a robot with value 0 (not recruited, no force): a neutral grey.
NEUTRAL = (0.60, 0.62, 0.68, 1.0)
#: Color of the climbing robot: a blue outside every value colormap.
CLIMBER_COLOR = (0.12, 0.47, 0.95, 1.0)
#: Value colormaps for ``color_for``: anchors (RGB, 0..1) spread over (0, vmax].
#: "heat" runs pale yellow -> orange -> red -> dark red; the OpenCV maps are also accepted.
COLORMAPS = {"heat": ((1.00, 0.90, 0.30), (0.99, 0.60, 0.10), (0.90, 0.25, 0.08), (0.55, 0.02, 0.18))}
_CV_MAPS = {"inferno": "COLORMAP_INFERNO", "magma": "COLORMAP_MAGMA", "plasma": "COLORMAP_PLASMA",
            "viridis": "COLORMAP_VIRIDIS", "turbo": "COLORMAP_TURBO", "hot": "COLORMAP_HOT"}


def _lut(cmap: str) -> np.ndarray:
    """(256, 3) RGB table in 0..1 for the value colormap ``cmap``."""
    if cmap in COLORMAPS:
        a = np.asarray(COLORMAPS[cmap], dtype=float)
        x = np.linspace(0, 1, len(a))
        s = np.linspace(0, 1, 256)
        return np.stack([np.interp(s, x, a[:, c]) for c in range(3)], axis=1)
    if cmap in _CV_MAPS:
        bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[None, :], getattr(cv2, _CV_MAPS[cmap]))[0]
        return bgr[:, ::-1] / 255.0
    raise ValueError(f"unknown colormap {cmap!r}; choose from {sorted(COLORMAPS) + sorted(_CV_MAPS)}")


def color_for(value: float, vmax: float, cmap: str = "heat") -> tuple[float, float, float, float]:
    """RGBA (0..1) for a robot's recruit value (0..J) or sensed force (sphere weights).

    0 (or less) is ``NEUTRAL`` grey; values in (0, vmax] run along ``cmap``
    from its first color (the smallest positive value is already clearly not
    grey) to its last (warmest); above vmax clips. vmax = 0 maps every
    positive value to the last color.
    """
    number(vmax, "vmax", lo=0.0)
    lut = _lut(cmap)
    if not value > 0:
        return NEUTRAL
    t = 1.0 if vmax == 0 else min(float(value) / vmax, 1.0)
    r, g, b = lut[int(round(t * 255))]
    return (float(r), float(g), float(b), 1.0)
