"""One re-match's record (:class:`Job`): what it matches, what it showed and what it measured (plain data)."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: ``Job.confidence_due`` while the stage map is being set (the colours ask for its confidence then).
SHOWING = "showing"


def is_due_map(due: Any, p2p: np.ndarray | None) -> bool:
    """True when ``due`` (a Job's ``confidence_due`` or ``errors_due``) is a weakref to the map ``p2p``."""
    return due is not None and due is not SHOWING and p2p is not None and due() is p2p


@dataclass
class Job:
    """One re-match: the landmarks it matches (cleaned pairs and their file keys) and the edit that caused it."""

    task: int
    key: tuple  # the landmarks as ((source_file, target_file), ...)
    pairs: np.ndarray | None  # (l, 2) cleaned [source, target], or None
    trigger: Any  # the undo-history command the maps attach to
    settings: Any  # RunSettings
    started: float = field(default_factory=time.perf_counter)
    stages: list[str] = field(default_factory=list)  # stages applied so far
    seconds: dict[str, float] = field(default_factory=dict)  # stage -> seconds from the edit to the map shown
    timings: dict[str, dict] = field(default_factory=dict)  # stage -> the worker's timings (RematchResult.timings)
    applied: threading.Event = field(default_factory=threading.Event)  # set once a posted stage was handled
    confidence_before: float | None = None  # the mean confidence of the map shown at the edit (None: unknown)
    confidence: dict[str, float] = field(default_factory=dict)  # stage -> the mean confidence of its map
    fast_confidence: bool = False  # the worker computes the first map's confidence too (not only the full map's)
    # the shown stage map whose confidence the worker computes: SHOWING while it is set, then a weakref
    confidence_due: Any = None
    # the map shown at the edit: the re-match's warm start offers it (PairSession.rematch's shown)
    shown: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)  # the worker's warnings (ShapeWarning ...), for the banner
    gt: Any = None  # the ground truth loaded at the edit (GroundTruth), or None
    measured_on: Any = None  # the model's source at the edit: the errors are measured on it (a Run's are)
    error: dict[str, float] = field(default_factory=dict)  # stage -> mean geodesic error at every ground-truth row
    errors_stage: str | None = None  # the stage whose map's errors the worker computes (the last, with ground truth)
    # the shown map whose errors the worker computes (the colours wait for them): SHOWING, then a weakref
    errors_due: Any = None
