"""Colour maps for grid map layers, as plain numpy (no matplotlib, no rerun).

Every map takes values normalised to [0, 1] and returns RGB in [0, 1]; turbo and viridis are
the lookup tables of :mod:`gridmap.io.images` (OpenCV's), so PNG exports and recordings match.
:func:`apply_colormap` normalises a layer by a value range and returns RGBA ``uint8`` with NaN
cells transparent, which is what the Rerun images and meshes take. :func:`unpack_rgb` reads
grid_map's packed colour layers (0xRRGGBB stored in the float's bit pattern, PCL's ``rgb``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np


def _lookup(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """A colour map interpolating the 256-entry table gridmap.io.images uses for PNGs, so
    recordings and exported images share their colours."""

    def colormap(t: np.ndarray) -> np.ndarray:
        from gridmap.io.images import colormap_lut

        lut = colormap_lut(name).astype(np.float64) / 255.0
        position = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0) * 255.0
        low = np.floor(position).astype(np.intp)
        high = np.minimum(low + 1, 255)
        weight = (position - low)[..., None]
        return lut[low] * (1.0 - weight) + lut[high] * weight

    return colormap


def _gray(t: np.ndarray) -> np.ndarray:
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return np.repeat(t[..., None], 3, axis=-1)


def _jet(t: np.ndarray) -> np.ndarray:
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return np.clip(
        np.stack([1.5 - np.abs(4 * t - 3), 1.5 - np.abs(4 * t - 2), 1.5 - np.abs(4 * t - 1)], -1),
        0.0,
        1.0,
    )


def _rainbow(t: np.ndarray) -> np.ndarray:
    """grid_map_visualization's intensity rainbow: hue from red (0) over green to blue (1)."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    hue = (1.0 - t) * 2.0 / 3.0  # blue (low) → red (high) like RViz's "Rainbow"
    h6 = hue * 6.0
    rgb = np.stack(
        [np.abs(h6 - 3.0) - 1.0, 2.0 - np.abs(h6 - 2.0), 2.0 - np.abs(h6 - 4.0)], axis=-1
    )
    return np.clip(rgb, 0.0, 1.0)


COLORMAPS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "turbo": _lookup("turbo"),
    "viridis": _lookup("viridis"),
    "gray": _gray,
    "jet": _jet,
    "rainbow": _rainbow,
}


def get_colormap(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The colour map called ``name``; ValueError listing the choices when unknown."""
    try:
        return COLORMAPS[name.lower()]
    except KeyError:
        raise ValueError(
            f"unknown colormap {name!r}; choose one of {', '.join(sorted(COLORMAPS))}"
        ) from None


def finite_range(values: np.ndarray) -> tuple[float, float]:
    """(min, max) of the finite values; (0, 1) when there are none; widened when flat."""
    finite = np.asarray(values)[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    if high <= low:
        return low - 0.5, low + 0.5
    return low, high


_PERCENTILE_SAMPLES = 20_000


def robust_range(
    values: np.ndarray, low_percentile: float = 1.0, high_percentile: float = 99.0
) -> tuple[float, float]:
    """(low, high) percentiles of the finite values, so a few outliers (a deep gap, spikes) do
    not squeeze every other value into one colour; (0, 1) without finite values."""
    finite = np.asarray(values)[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    if finite.size > _PERCENTILE_SAMPLES:  # evenly spaced sample: colours need no exact rank
        finite = finite[:: finite.size // _PERCENTILE_SAMPLES]
    low, high = (float(v) for v in np.percentile(finite, [low_percentile, high_percentile]))
    if high <= low:
        return finite_range(finite)
    return low, high


def normalize(values: np.ndarray, value_range: tuple[float, float] | None = None) -> np.ndarray:
    """Values mapped linearly to [0, 1] (clipped) by ``value_range`` (default: finite range)."""
    low, high = finite_range(values) if value_range is None else value_range
    span = high - low if high != low else 1.0
    with np.errstate(invalid="ignore"):
        return np.clip((np.asarray(values, dtype=np.float64) - low) / span, 0.0, 1.0)


def apply_colormap(
    values: np.ndarray,
    colormap: str = "turbo",
    value_range: tuple[float, float] | None = None,
    nan_alpha: int = 0,
) -> np.ndarray:
    """RGBA ``uint8`` of shape ``values.shape + (4,)``; NaN/inf cells get alpha ``nan_alpha``.

    Values are quantized to the colour map's 256 entries (as the PNG export does), which keeps
    this a single table lookup.
    """
    values = np.asarray(values)
    lut = colormap_table(colormap)
    t = np.nan_to_num(normalize(values, value_range), nan=0.0)
    rgba = lut[np.rint(t * 255.0).astype(np.intp)]
    finite = np.isfinite(values)
    if not finite.all():
        rgba[~finite] = (0, 0, 0, nan_alpha)
    return rgba


@functools.cache
def colormap_table(name: str) -> np.ndarray:
    """The (256, 4) RGBA uint8 table of colour map ``name`` (alpha 255); read-only."""
    rgb = get_colormap(name)(np.linspace(0.0, 1.0, 256))
    table = np.full((256, 4), 255, dtype=np.uint8)
    table[:, :3] = np.round(rgb * 255.0).astype(np.uint8)
    table.flags.writeable = False
    return table


def color_value_to_rgba(value: int, alpha: int = 255) -> tuple[int, int, int, int]:
    """grid_map_visualization's integer ``color`` parameter (0xRRGGBB) as an RGBA tuple."""
    value = int(value)
    return (value >> 16) & 0xFF, (value >> 8) & 0xFF, value & 0xFF, alpha
