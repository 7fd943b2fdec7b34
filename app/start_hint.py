"""The hint after a hopeless initial map: when the start's mean confidence is low, say what to do.

An automatic start (no landmarks) on a full -> partial pair is scrambled (user16: mean confidence
0.017), and refining it does not make it right; two or three landmarks do. The run's step 0 carries
the start's mean confidence (:func:`corrkit.confidence.map_confidence`, over every target vertex,
``-1`` counting 0); below :data:`LOW_START_CONFIDENCE` the banner says to add landmarks or ask for
a suggestion. The threshold was chosen on FAUST_r training pairs (``benchmarks/app17_start_hint.py``,
docs/studies/app17.md).
"""

from __future__ import annotations

import math

#: A start whose mean confidence is below this gets the hint (chosen on FAUST_r training pairs).
LOW_START_CONFIDENCE = 0.3


def start_hint(mean_confidence: float | None, landmarks: int) -> str | None:
    """The banner's hint for an initial map of mean confidence ``mean_confidence`` made with
    ``landmarks`` landmark pairs, or None when the start does not need one (or is unknown)."""
    if mean_confidence is None or not math.isfinite(mean_confidence) or mean_confidence >= LOW_START_CONFIDENCE:
        return None
    more = "2–3 more landmarks" if landmarks else "2–3 landmarks"
    return (f"The initial map is probably wrong (mean confidence {mean_confidence:.2f}, below "
            f"{LOW_START_CONFIDENCE:g}): add {more} (L), or Suggest (S), then Re-run initial map "
            "(Pipeline panel).")
