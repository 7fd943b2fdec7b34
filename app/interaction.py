"""What a click on a view does: explore the map, add a landmark pair, or move a landmark (plain Python).

:class:`Interaction` is a small state machine over the session model. Its state:

- ``landmark_mode``: clicks add pairs instead of exploring;
- ``pending``: the first vertex of a pair being added (:class:`Pending`), waiting for its match on
  the other shape. A *suggested* landmark (:meth:`Interaction.suggest`) is the same state with the
  target vertex chosen by the program: the next click on the source completes the pair, in any
  mode, and a click on the target moves the suggested vertex there;
- ``move_side``: the selected landmark's side waiting for its new vertex;
- ``pick``: the explored point and its match (:class:`Pick`), with ``pick_error``, its geodesic
  error when there is ground truth (computed on a worker).

The views turn mouse clicks into :meth:`Interaction.click` / :meth:`Interaction.miss` calls and
draw :meth:`Interaction.markers`; ``events.changed`` says the markers changed and
``events.status`` carries a line for the status bar. Refused edits raise
:class:`~corrkit.errors.LandmarkError` after the state was made consistent.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from psygnal import Signal, SignalGroup

from corrkit.errors import LandmarkError

from . import colors as _colors
from .model import Landmark, SessionModel
from .tasks import TaskRunner

SOURCE, TARGET = 0, 1
SIDE_NAMES = ("source", "target")


class Pick(NamedTuple):
    """An explored point: cleaned source and target vertices (None without a map) and the side clicked."""

    source: int | None
    target: int | None
    side: int


class Pending(NamedTuple):
    """The first vertex of a landmark pair: the side, its cleaned vertex, and whether the program suggested it."""

    side: int
    vertex: int
    suggested: bool = False


class InteractionEvents(SignalGroup):
    """``changed``: markers or modes changed; ``status``: a message for the user."""

    changed = Signal()
    status = Signal(str)


def landmark_at(vertices: np.ndarray, landmark_vertices: np.ndarray, vertex: int, radius: float) -> int | None:
    """Index into ``landmark_vertices`` of the marker (a sphere of ``radius``) covering ``vertex``, or None."""
    if len(landmark_vertices) == 0:
        return None
    d = np.linalg.norm(vertices[landmark_vertices] - vertices[vertex], axis=1)
    k = int(np.argmin(d))
    return k if d[k] <= radius else None


class Interaction:
    """The pick / landmark / move state machine of one session."""

    def __init__(self, model: SessionModel, tasks: TaskRunner | None = None):
        self.events = InteractionEvents()
        self.model = model
        self.tasks = tasks
        self.landmark_mode = False
        self.pending: Pending | None = None
        self.move_side: int | None = None
        self.pick: Pick | None = None
        self.pick_error: float | None = None
        self.pick_task: int | None = None
        model.events.pair.connect(self.reset)
        model.events.map.connect(self._on_map)
        model.events.selection.connect(self._on_selection)
        if tasks is not None:
            tasks.events.finished.connect(self._on_task_finished)
            tasks.events.failed.connect(self._on_task_ended)
            tasks.events.cancelled.connect(self._on_task_ended)

    # --- inputs -----------------------------------------------------------------------------------
    def click(self, side: int, vertex: int, hit: Landmark | None = None) -> None:
        """A click hit cleaned ``vertex`` on ``side``; ``hit`` is the landmark whose marker it touched."""
        m = self.model
        if not m.has_pair:
            return
        if self.move_side is not None and m.selected_uid is not None:
            if side != self.move_side:
                self._status(f"Click on the {SIDE_NAMES[self.move_side]} to move the landmark (Esc cancels).")
                return
            m.move_landmark(m.selected_uid, side, vertex)
            self.set_move(None)
            self._status(f"Landmark moved to {SIDE_NAMES[side]} vertex {m.file_index(side, vertex)}.")
            return
        if self.pending is not None and self.pending.suggested:
            if side == TARGET:
                self.suggest(vertex, moved=True)
            else:
                self._landmark_click(side, vertex)
            return
        if self.landmark_mode:
            if hit is not None and self.pending is None:
                m.select(hit.uid)
                self._status(f"Landmark {hit.name} selected (source {hit.source}, target {hit.target}).")
                return
            self._landmark_click(side, vertex)
        else:
            if hit is not None:
                m.select(hit.uid)
            self.explore(side, vertex)

    def miss(self, side: int) -> None:
        """A click beside the shape clears the explored point."""
        if self.pick is not None and not self.landmark_mode:
            self._clear_pick()
            self.events.changed.emit()

    def escape(self) -> None:
        """Cancel a half-made pair, a move and the explored point."""
        self.pending = None
        self.move_side = None
        self._clear_pick()
        self.events.changed.emit()
        self._status("Cancelled.")

    def set_landmark_mode(self, on: bool) -> None:
        """Turn landmark mode on or off (clicks add pairs instead of exploring the map)."""
        self.landmark_mode = bool(on)
        self.pending = None
        self._clear_pick()
        if on:
            self._status("Landmark mode: click a vertex on the source, then its match on the target.")
        else:  # the previous line ("Cancelled.", "Landmark mode: click …") no longer applies
            self._status("Landmark mode off: a click explores the map.")
        self.events.changed.emit()

    def suggest(self, target_vertex: int, moved: bool = False) -> None:
        """Wait for the source vertex matching the suggested (cleaned) ``target_vertex``; Esc cancels."""
        m = self.model
        if not m.has_pair:
            return
        self.pending = Pending(TARGET, int(target_vertex), True)
        self.move_side = None
        self._clear_pick()
        what = "Suggestion moved" if moved else "Suggested landmark"
        # what to do first: a narrow window's status bar cuts the end of the line
        self._status(f"{what}: click its match on the source (S: next; Esc: cancel; a click on the target "
                     f"moves it). Target vertex {m.file_index(TARGET, target_vertex)}.")
        self.events.changed.emit()

    @property
    def suggested(self) -> int | None:
        """The suggested target vertex waiting for its source match (None when there is none)."""
        return self.pending.vertex if self.pending is not None and self.pending.suggested else None

    def set_move(self, side: int | None) -> None:
        """Wait for a click giving the selected landmark's new vertex on ``side`` (None: stop waiting)."""
        if side is not None and self.model.selected_uid is None:
            side = None
        self.move_side = side
        if side is not None:
            self.pending = None
            self._status(f"Click the new position on the {SIDE_NAMES[side]} (Esc cancels).")
        self.events.changed.emit()

    def reset(self) -> None:
        """Forget every pending click (a new pair was loaded)."""
        self.pending = None
        self.move_side = None
        self._clear_pick()
        self.events.changed.emit()

    def hint(self) -> str:
        """One line of help for the landmark table."""
        if self.suggested is not None:
            return "Suggested landmark: click its match on the source (Esc cancels)."
        if self.landmark_mode:
            return "Landmark mode: click a source vertex, then its match on the target."
        return "Turn on landmark mode (L) to add pairs; select a row to move or delete it."

    # --- exploring ----------------------------------------------------------------------------------
    def explore(self, side: int, vertex: int) -> None:
        """Show the match of cleaned ``vertex`` on ``side`` (and its error when there is ground truth)."""
        m = self.model
        if side == SOURCE:
            unmatched = m.source_unmatched()  # outside the map's image: its nearest preimage is no match
            s, t = vertex, None if unmatched is not None and unmatched[vertex] else m.match_of_source(vertex)
        else:
            s, t = m.match_of_target(vertex), vertex
        self.pick = Pick(s, t, side)
        self.pick_error = None
        self.events.changed.emit()
        self._status(self.pick_text())
        self._start_pick_error()

    def pick_text(self) -> str:
        """The status line describing :attr:`pick` (file vertex indices, 0-based)."""
        if self.pick is None:
            return ""
        s, t, side = self.pick
        m = self.model
        parts = []
        if side == SOURCE:
            parts.append(f"source vertex {m.file_index(SOURCE, s)}")
            if t is not None:
                parts.append(f"→ target vertex {m.file_index(TARGET, t)}")
            else:
                parts.append("(no map: no match)" if m.display_map is None
                             else "→ no counterpart (no target vertex maps to or near it)")
            if t is not None and m.display_map is not None and int(m.display_map[t]) != s:
                parts.append(f"(nearest preimage; it maps to source {m.file_index(SOURCE, int(m.display_map[t]))})")
        else:
            parts.append(f"target vertex {m.file_index(TARGET, t)}")
            if s is not None:
                parts.append(f"→ source vertex {m.file_index(SOURCE, s)}")
            else:
                parts.append("(no map: no match)" if m.display_map is None else "→ no counterpart (unmatched part)")
        if m.gt is not None and t is not None and m.display_map is not None:
            if self.pick_error is not None:
                parts.append(f"· geodesic error {self.pick_error:.4f} √area")
            elif m.gt.source_for_target(t) is None:
                parts.append("· no ground truth at this target vertex")
            else:
                parts.append("· geodesic error …")
        return "Picked " + " ".join(parts) + "  (indices in the files' vertex order, 0-based)"

    # --- markers ------------------------------------------------------------------------------------
    def markers(self, side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[int, str, np.ndarray]]]:
        """``(cleaned vertices, colours (l, 3), size factors, labels)`` of the markers on ``side``.

        One sphere per landmark (the selected one larger), the explored point, and the first click
        of a pair being added (a suggestion: in its own colour, labelled "?"); labels are
        ``(vertex, name, colour)``.
        """
        m = self.model
        verts, cols, scales, labels = [], [], [], []
        if m.has_pair:
            for lm, v in zip(m.landmarks, m.landmark_clean(side), strict=True):
                c = _colors.landmark_color(lm.uid - 1)
                verts.append(int(v))
                cols.append(c)
                scales.append(1.6 if lm.uid == m.selected_uid else 1.0)
                labels.append((int(v), lm.name, c))
            if self.pick is not None and self.pick[side] is not None:
                verts.append(self.pick[side])
                cols.append(_colors.PICK_COLOR)
                scales.append(0.9)
            if self.pending is not None and self.pending.side == side:
                verts.append(self.pending.vertex)
                cols.append(_colors.SUGGESTION_COLOR if self.pending.suggested else _colors.PENDING_COLOR)
                # a suggestion is shown close up (framed): a larger sphere would hide the colours around it
                scales.append(1.0 if self.pending.suggested else 1.3)
                if self.pending.suggested:
                    labels.append((self.pending.vertex, "?", _colors.SUGGESTION_COLOR))
        return np.array(verts, dtype=np.int64), np.array(cols).reshape(-1, 3), np.array(scales), labels

    # --- internals ----------------------------------------------------------------------------------
    def _status(self, text: str) -> None:
        self.events.status.emit(text)

    def _landmark_click(self, side: int, vertex: int) -> None:
        m = self.model
        if self.pending is None or self.pending.side == side:
            self.pending = Pending(side, vertex)
            self._status(
                f"{SIDE_NAMES[side].capitalize()} vertex {m.file_index(side, vertex)} chosen; "
                f"now click its match on the {SIDE_NAMES[1 - side]} (Esc cancels)."
            )
            self.events.changed.emit()
            return
        first = self.pending
        self.pending = None
        s, t = (first.vertex, vertex) if first.side == SOURCE else (vertex, first.vertex)
        try:
            lm = m.add_landmark(s, t)
        except LandmarkError:
            if first.suggested:
                self.pending = first  # a suggestion waits for another source click
            raise
        finally:
            self.events.changed.emit()
        self._status(f"Landmark {lm.name} added: source {lm.source} ↔ target {lm.target}.")

    def _clear_pick(self) -> None:
        self.pick = None
        self.pick_error = None
        if self.pick_task is not None and self.tasks is not None:
            self.tasks.cancel(self.pick_task)
        self.pick_task = None

    def _on_map(self) -> None:
        if self.pick is not None:
            side = self.pick.side
            v = self.pick[side]
            self._clear_pick()
            if v is not None and self.model.has_pair:
                self.explore(side, v)
            else:
                self.events.changed.emit()

    def _on_selection(self) -> None:
        if self.model.selected_uid is None and self.move_side is not None:
            self.move_side = None
        self.events.changed.emit()

    def _start_pick_error(self) -> None:
        m = self.model
        if self.tasks is None or self.pick is None or m.gt is None or m.display_map is None:
            return
        t = self.pick.target
        if t is None or m.display_map[t] < 0:  # unmatched (a partial map): no error to show
            return
        true_s = m.gt.source_for_target(t)
        if true_s is None or true_s < 0:
            return
        src, p2p, pick = m.source, m.display_map, self.pick

        def run(ctx):
            from .geodesic import map_errors

            return pick, float(map_errors(src, [true_s], [t], p2p, remember=False)[0])

        self.pick_task = self.tasks.start(run, "pick-error", background=True)

    def _on_task_finished(self, task_id: int, result) -> None:
        if task_id != self.pick_task:
            return
        self.pick_task = None
        pick, err = result
        if pick == self.pick:
            self.pick_error = err
            self._status(self.pick_text())

    def _on_task_ended(self, task_id: int, *_) -> None:
        if task_id == self.pick_task:
            self.pick_task = None
