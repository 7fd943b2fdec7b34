"""Vertex colourings: map pull-back, error scale and landmark palette (numpy only).

The source's position colours are :func:`corrkit.export.position_colors` (the same in the views
and in exported PLY files).
"""

from __future__ import annotations

import numpy as np

#: Colour of a shape with nothing to show (no map).
NEUTRAL = np.array([0.74, 0.74, 0.76])

#: Distinct landmark colours (chosen by hand to stay apart from each other on a light background).
LANDMARK_PALETTE = np.array(
    [
        [0.90, 0.10, 0.10],
        [0.10, 0.45, 0.90],
        [0.10, 0.70, 0.20],
        [0.95, 0.55, 0.00],
        [0.60, 0.20, 0.80],
        [0.00, 0.75, 0.80],
        [0.95, 0.20, 0.65],
        [0.55, 0.35, 0.15],
        [0.50, 0.80, 0.10],
        [0.20, 0.20, 0.55],
    ]
)

PICK_COLOR = np.array([0.05, 0.05, 0.05])
PENDING_COLOR = np.array([1.0, 1.0, 1.0])
#: A suggested landmark's marker (magenta: apart from the landmark palette and the error scale).
SUGGESTION_COLOR = np.array([0.85, 0.0, 0.85])

# Anchors of the error scale: 0 = pale blue (good; distinct from the white background) ... 1 = dark red.
_ERROR_ANCHORS = np.array(
    [
        [0.66, 0.78, 0.93],
        [0.99, 0.88, 0.50],
        [0.99, 0.55, 0.24],
        [0.89, 0.20, 0.11],
        [0.55, 0.00, 0.15],
    ]
)

#: Smallest top of the error scale, in units of sqrt(area): a near-perfect map stays pale instead of
#: having its tiny errors stretched over the whole scale.
ERROR_SCALE_FLOOR = 0.05


def landmark_color(i: int) -> np.ndarray:
    """RGB in [0, 1] of landmark number ``i`` (cycles through :data:`LANDMARK_PALETTE`)."""
    return LANDMARK_PALETTE[int(i) % len(LANDMARK_PALETTE)]


def pull_back(source_colors: np.ndarray, p2p: np.ndarray) -> np.ndarray:
    """Target colours from source colours through ``p2p`` (``p2p[j]`` = source of target ``j``);
    ``-1`` (no counterpart, a partial map) is grey, as in the exported PLY
    (:func:`corrkit.export.pull_back_colors`)."""
    from corrkit.export import pull_back_colors

    return pull_back_colors(source_colors, p2p)


def error_colormap(t: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] (clipped) to RGB along the pale-to-dark-red error scale."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0, 1) * (len(_ERROR_ANCHORS) - 1)
    i = np.minimum(t.astype(np.int64), len(_ERROR_ANCHORS) - 2)
    f = (t - i)[..., None]
    return (1 - f) * _ERROR_ANCHORS[i] + f * _ERROR_ANCHORS[i + 1]


def confidence_colors(confidence: np.ndarray) -> np.ndarray:
    """Colours for confidences in [0, 1]: 1 (reliable) pale blue to 0 (unreliable) dark red (error scale reversed)."""
    c = np.asarray(confidence, dtype=np.float64)
    out = error_colormap(1.0 - np.where(np.isfinite(c), c, 1.0))
    out[~np.isfinite(c)] = NEUTRAL
    return out


def error_colors(errors: np.ndarray, vmax: float | None = None) -> tuple[np.ndarray, float]:
    """Colours for per-vertex errors and the top of the scale.

    The top is the 99th percentile of the errors, but at least :data:`ERROR_SCALE_FLOOR`; NaN
    errors get the neutral colour.
    """
    e = np.asarray(errors, dtype=np.float64)
    finite = e[np.isfinite(e)]
    if vmax is None:
        vmax = max(float(np.percentile(finite, 99)) if len(finite) else 0.0, ERROR_SCALE_FLOOR)
    vmax = max(vmax, 1e-12)
    out = error_colormap(np.where(np.isfinite(e), e, 0) / vmax)
    out[~np.isfinite(e)] = NEUTRAL
    return out, vmax
