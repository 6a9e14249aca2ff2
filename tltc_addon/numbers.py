"""Numbers as a person reads them in the panel and the viewport: plain decimals with a few significant
digits, never scientific notation ("< 0.001" below what is worth showing). No bpy here: unit-tested
directly."""

from __future__ import annotations

import math


def finite(values: dict, paths) -> bool:
    """Is every number of values[p] for p in paths finite (each a number or a sequence of numbers, as a
    camera's channel values are)?"""
    for p in paths:
        v = values[p]
        if not (all(math.isfinite(x) for x in v) if hasattr(v, "__len__") else math.isfinite(v)):
            return False
    return True


def plain(value: float, significant: int = 2, smallest: float = 0.001) -> str:
    """`value` rounded to `significant` digits in plain decimals: 4100.0 -> '4100', 0.0123 -> '0.012',
    44.31 -> '44'; '< 0.001' for a magnitude under `smallest` (and not 0); '0' for 0; '—' when not finite."""
    if not math.isfinite(value):
        return "—"
    if value == 0.0:
        return "0"
    size = abs(value)
    if size < smallest:
        return f"< {_decimals(smallest)}" if value > 0 else f"> -{_decimals(smallest)}"
    places = significant - 1 - math.floor(math.log10(size))  # negative: rounds to tens, hundreds, ...
    rounded = round(value, places)
    if rounded != 0.0 and math.floor(math.log10(abs(rounded))) > math.floor(math.log10(size)):
        places -= 1  # 9.96 -> 10, not 10.0
        rounded = round(value, places)
    return f"{rounded:.{max(0, places)}f}"


def _decimals(x: float) -> str:
    return f"{x:.{max(0, -math.floor(math.log10(x)))}f}"


def pixels(value: float) -> str:
    """A pixel error as the panel lists it: '0.42 px', '14.1 px', '< 0.01 px', '—' when unknown."""
    if not math.isfinite(value) or value < 0.0:
        return "—"
    if value < 0.005:
        return "< 0.01 px"
    if value < 10.0:
        return f"{value:.2f} px"
    if value < 1000.0:
        return f"{value:.1f} px"
    if value < 1e6:
        return f"{value:.0f} px"
    return "over a million px"  # a camera far astray: the digits say nothing more
