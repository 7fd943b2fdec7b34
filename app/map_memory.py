"""What the correction loop knows about each map it has seen, keyed by the map object (weakly).

A map (a ``(n_target,)`` array) is remembered by identity, never by contents: the landmarks it was
computed for, its landmarks' residuals before pinning, and its per-vertex confidence (for the last
``keep`` maps, so that an undo shows the earlier map's confidence colours at once). Entries go when
their map is garbage.
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np


class MapMemory:
    """Landmark key, residuals and confidence per map object (see the module docstring)."""

    def __init__(self, keep: int = 8):
        self.keep = int(keep)
        self._keys: dict[int, tuple[Any, tuple]] = {}  # id(p2p) -> (weakref(p2p), landmark key)
        self._residuals: dict[int, tuple[Any, dict]] = {}  # id(p2p) -> (weakref(p2p), {(s, t): residual})
        self._confidence: list[tuple[Any, np.ndarray]] = []  # (weakref(p2p), (n,) values), newest last

    def clear(self) -> None:
        """Forget every map (another pair was opened)."""
        self._keys.clear()
        self._residuals.clear()
        self._confidence = []

    def landmarks_of(self, p2p: np.ndarray | None) -> tuple | None:
        """The landmark key ``p2p`` was computed for (None: no map, or one not seen)."""
        entry = self._keys.get(id(p2p)) if p2p is not None else None
        return entry[1] if entry is not None and entry[0]() is p2p else None

    def register(self, p2p: np.ndarray | None, key: tuple) -> None:
        """Remember that ``p2p`` was computed for the landmarks ``key``."""
        if p2p is not None:
            self._keys = {k: v for k, v in self._keys.items() if v[0]() is not None}
            self._keys[id(p2p)] = (weakref.ref(p2p), key)

    def set_residuals(self, p2p: np.ndarray, keys, residuals) -> bool:
        """Remember ``residuals[i]`` of the landmark pair ``keys[i]`` in ``p2p``; False when they do not fit."""
        if residuals is None or len(residuals) != len(keys):
            return False
        self._residuals = {k: v for k, v in self._residuals.items() if v[0]() is not None}
        values = {tuple(map(int, k)): float(r) for k, r in zip(keys, residuals, strict=True)}
        self._residuals[id(p2p)] = (weakref.ref(p2p), values)
        return True

    def residuals_of(self, p2p: np.ndarray | None) -> dict[tuple[int, int], float]:
        """``{(source_file, target_file): residual}`` of ``p2p`` (empty when unknown)."""
        entry = self._residuals.get(id(p2p)) if p2p is not None else None
        return entry[1] if entry is not None and entry[0]() is p2p else {}

    def confidence_of(self, p2p: np.ndarray | None) -> np.ndarray | None:
        """The confidence ``(n,)`` of ``p2p`` when it is known (None otherwise)."""
        if p2p is None:
            return None
        return next((values for ref, values in reversed(self._confidence) if ref() is p2p), None)

    def keep_confidence(self, p2p: np.ndarray, values: np.ndarray) -> None:
        """Remember the confidence of ``p2p`` (the oldest of more than ``keep`` maps is forgotten)."""
        kept = [kv for kv in self._confidence if kv[0]() is not None and kv[0]() is not p2p]
        self._confidence = [*kept[-(self.keep - 1):], (weakref.ref(p2p), np.asarray(values, dtype=np.float64))]
