"""Legible text on a coloured cell: the one contrast rule of quadgait's pictures (heatmaps, the atlas's coverage).

:func:`text_color` picks black or white, whichever contrasts more with the cell by WCAG 2's
relative luminance; either way the contrast is at least 4.58:1 (WCAG AA asks 4.5:1 for text).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["luminance", "text_color"]


def luminance(color: Any) -> float:
    """WCAG 2 relative luminance of an sRGB colour (any matplotlib colour: a name, hex, RGB or RGBA)."""
    from matplotlib.colors import to_rgba

    c = np.asarray(to_rgba(color)[:3], float)
    c = np.where(c <= 0.03928, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return float(0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2])


def text_color(color: Any) -> str:
    """Black or white, whichever contrasts more with ``color``."""
    lum = luminance(color)
    return "black" if (lum + 0.05) / 0.05 >= 1.05 / (lum + 0.05) else "white"
