"""Suggested landmarks for the shown map (:func:`corrkit.suggest.suggest_landmarks`), on request.

Mixed into :class:`~.correction.Correction`, which owns the model, the task runner, the confidence
of each map and the ``suggestions`` event: the first request for a map computes :data:`SUGGESTIONS`
target vertices on a worker (after the map's confidence when it is not known yet), most useful
first; later requests walk through them. A partial map's unmatched target vertices are never
suggested (they have no source point to click).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

#: How many suggestions one request computes (Suggest again walks through them).
SUGGESTIONS = 5


class LandmarkSuggestions:
    """The suggestions of a :class:`~.correction.Correction` (which calls :meth:`_init_suggestions`)."""

    def _init_suggestions(self) -> None:
        self.suggestions: list[int] = []  # cleaned target vertices, most useful first
        self.suggestion_index = -1
        self._suggest_for: Any = None  # weakref to the map the suggestions were made for
        self.suggest_task: int | None = None
        self._suggest_task_for: Any = None  # weakref to the map suggest_task suggests landmarks for

    def _clear_suggestions(self) -> None:
        self.suggestions, self.suggestion_index, self._suggest_for = [], -1, None

    def suggest(self) -> int | None:
        """The next suggested target vertex (cleaned) for the shown map, or None while it is computed.

        The first call computes :data:`SUGGESTIONS` of them (after the confidence if needed);
        ``events.suggestions`` fires when they are ready. Later calls walk through the list.
        """
        m = self.model
        if m.p2p is None:
            return None
        if self.suggestions and self._suggest_for is not None and self._suggest_for() is m.p2p:
            self.suggestion_index = (self.suggestion_index + 1) % len(self.suggestions)
            return self.suggestions[self.suggestion_index]
        if self._running_for(self.suggest_task, self._suggest_task_for, m.p2p):
            return None
        p2p, source, target = m.p2p, m.source, m.target
        conf = self.confidence_of(p2p)
        pairs = np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1) if m.landmarks else None

        def run(ctx):
            from corrkit.confidence import map_confidence
            from corrkit.suggest import suggest_landmarks

            values = conf
            if values is None:
                ctx.report("Confidence of the map…", -1.0)
                values = map_confidence(source, target, p2p, None, pairs)
            ctx.report("Suggesting landmarks…", -1.0)
            matched = p2p >= 0  # a partial map's unmatched targets have no point on the source to click
            if matched.all():
                return p2p, values, suggest_landmarks(target, values, pairs, SUGGESTIONS)
            chosen = suggest_landmarks(target, np.where(matched, values, 1.0), pairs, 3 * SUGGESTIONS)
            return p2p, values, chosen[matched[chosen]][:SUGGESTIONS]

        self.suggest_task = self.tasks.start(run, "suggest")
        self._suggest_task_for = weakref.ref(p2p)
        return None

    def _suggestions_ready(self, p2p: np.ndarray, values: np.ndarray, chosen: np.ndarray) -> None:
        """The suggest task's result (GUI thread): kept and announced when its map is still shown."""
        if self.model.p2p is not p2p:
            return
        if self.confidence_of(p2p) is None:
            self._apply_confidence(None, p2p, values)
        self.suggestions = [int(j) for j in chosen]
        self.suggestion_index = 0
        self._suggest_for = weakref.ref(p2p)
        self.events.suggestions.emit()
