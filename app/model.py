"""The session model: the shape pair, the current map, ground truth and landmarks with undo.

Plain Python (no Qt): views observe a :class:`SessionModel` through its psygnal events
(``model.events.map.connect(...)``) and never own its data; whatever computes maps only needs
:meth:`SessionModel.set_map`. Landmark indices are stored as 0-based **file** vertex indices (the
files' own vertex order); ``landmark_clean`` translates them to the cleaned vertices the views
show. Every landmark edit is a command on :attr:`SessionModel.undo_stack`; a map can join the
newest edit (:meth:`SessionModel.commit_map`), so that undo restores map and landmarks together.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from psygnal import Signal, SignalGroup

from corrkit.errors import LandmarkError, MapError

from .commands import Command, CommandStack


@dataclass(frozen=True)
class Landmark:
    """A landmark pair: 0-based file vertex indices on source and target, a name and a colour id."""

    source: int
    target: int
    name: str
    uid: int


@dataclass
class GroundTruth:
    """Known correspondences: row ``k`` says target vertex ``target[k]`` matches source ``source[k]``.

    Cleaned vertex indices, every row as read (a target vertex may occur on several rows, as in
    FAUST's ``.vts`` files); errors are averaged over these rows, as the FAUST protocol and
    :func:`corrkit.evaluation.mean_geodesic_error` do. ``dense`` is a full map over target vertices
    (from each vertex's first row) when the rows cover every target vertex.
    """

    target: np.ndarray
    source: np.ndarray
    label: str
    dense: np.ndarray | None = None
    _lookup: dict = field(default_factory=dict, repr=False)

    @property
    def n_rows(self) -> int:
        """Number of ground-truth rows."""
        return len(self.target)

    def source_for_target(self, j: int) -> int | None:
        """The true source vertex of target vertex ``j`` (its first row), or None without ground truth."""
        if self.dense is not None:
            s = int(self.dense[j])
            return s if s >= 0 else None  # -1: no counterpart
        if not self._lookup:
            for t, s in zip(self.target[::-1], self.source[::-1], strict=True):
                self._lookup[int(t)] = int(s)  # reversed: the first row wins
        return self._lookup.get(int(j))


class SessionEvents(SignalGroup):
    """What a :class:`SessionModel` announces (each fires after the change)."""

    pair = Signal()
    map = Signal()
    ground_truth = Signal()
    landmarks = Signal()
    selection = Signal()
    dirty = Signal(bool)


class SetLandmarks(Command):
    """Replace the landmark list (and the selection); undo puts the previous list back."""

    def __init__(self, model: SessionModel, before: list[Landmark], after: list[Landmark], text: str,
                 select: int | None):
        super().__init__(text)
        self.model, self.before, self.after, self.select = model, before, after, select
        self.select_before = model.selected_uid

    def redo(self) -> None:
        self.model.replace_landmarks(self.after, self.select)

    def undo(self) -> None:
        self.model.replace_landmarks(self.before, self.select_before)


class SetMap(Command):
    """Replace the current map; undo puts the previous map (and its label) back."""

    def __init__(self, model: SessionModel, p2p: np.ndarray | None, label: str):
        super().__init__(f"map {label}" if label else "map")
        self.model = model
        self.before = (model.p2p, model.map_label)
        self.after = (p2p, label)

    def redo(self) -> None:
        self.model.set_map(*self.after)

    def undo(self) -> None:
        self.model.set_map(*self.before)


class SessionModel:
    """Shapes, map, ground truth and landmarks of one session; :attr:`events` announce each change."""

    def __init__(self) -> None:
        self.events = SessionEvents()
        self.source = None
        self.target = None
        self.p2p: np.ndarray | None = None
        self.map_label = ""
        self.gt: GroundTruth | None = None
        self.landmarks: list[Landmark] = []
        self.saved_landmarks: list[Landmark] = []
        self.landmark_path: Path | None = None
        #: True if :attr:`landmark_path` holds 1-based indices (the app read it so): saving to it keeps them 1-based
        self.landmark_one_based = False
        self.selected_uid: int | None = None
        self.undo_stack = CommandStack()
        self._next_uid = 1
        self._inverse: np.ndarray | None = None
        self._source_unmatched: np.ndarray | None = None
        self._dirty = False

    # --- pair, map, ground truth ------------------------------------------------------------------
    @property
    def has_pair(self) -> bool:
        """True once a source and a target are loaded."""
        return self.source is not None and self.target is not None

    def set_pair(self, source, target) -> None:
        """Replace the shapes; clears map, ground truth, landmarks and the undo history."""
        self.source, self.target = source, target
        self.p2p, self.map_label, self.gt, self._inverse = None, "", None, None
        self._source_unmatched = None
        self.undo_stack.clear()
        self.landmarks, self.saved_landmarks, self.landmark_path = [], [], None
        self.landmark_one_based = False
        self.selected_uid = None
        self._next_uid = 1
        self._update_dirty()
        ev = self.events
        for signal in (ev.pair, ev.map, ev.ground_truth, ev.landmarks, ev.selection):
            signal.emit()

    def set_map(self, p2p: np.ndarray | None, label: str = "") -> None:
        """Set the current pointwise map (cleaned indices, ``p2p[j]`` = source of target ``j``, ``-1``
        where a partial map has no counterpart); not undoable."""
        if p2p is not None:
            p2p = np.asarray(p2p, dtype=np.int64)
            if self.target is None or len(p2p) != self.target.n_vertices:
                raise MapError("the map does not have one entry per target vertex")
            if len(p2p) and (p2p.min() < -1 or p2p.max() >= self.source.n_vertices):
                raise MapError("the map refers to source vertices that do not exist")
        self.p2p, self.map_label, self._inverse = p2p, label if p2p is not None else "", None
        self._source_unmatched = None
        self.events.map.emit()

    def set_map_label(self, label: str) -> None:
        """Change the words describing the current map."""
        if self.p2p is not None and label != self.map_label:
            self.map_label = label
            self.events.map.emit()

    def commit_map(self, p2p: np.ndarray | None, label: str = "", attach: bool = True, to=None) -> None:
        """Set the map as an undoable step; with ``attach`` it joins step ``to`` (default: the newest).

        A map computed from a landmark edit is attached to that edit, so one undo restores the
        landmarks and the map that went with them.
        """
        command = SetMap(self, p2p, label)
        if attach:
            self.undo_stack.attach(command, to)
        else:
            self.undo_stack.push(command)

    def set_ground_truth(self, gt: GroundTruth | None) -> None:
        """Set (or clear) the ground truth."""
        self.gt = gt
        if self.p2p is None:
            self._inverse = self._source_unmatched = None
        self.events.ground_truth.emit()
        self.events.map.emit()

    @property
    def display_map(self) -> np.ndarray | None:
        """The map shown and picked through: the current map, else a dense ground truth."""
        if self.p2p is not None:
            return self.p2p
        if self.gt is not None and self.gt.dense is not None:
            return self.gt.dense
        return None

    @property
    def display_map_label(self) -> str:
        """Words for the map that is shown."""
        if self.p2p is not None:
            return self.map_label or "current map"
        if self.display_map is not None:
            return f"ground truth ({self.gt.label})"
        return ""

    def inverse(self) -> np.ndarray | None:
        """For each source vertex, a target vertex mapped to it (nearest preimage where none is)."""
        m = self.display_map
        if m is None:
            return None
        if self._inverse is None:
            from corrkit.export import inverse_p2p

            self._inverse = inverse_p2p(m, self.source.vertices)
        return self._inverse

    def source_unmatched(self) -> np.ndarray | None:
        """Bool per source vertex: no target vertex maps to or near it (the displayed map's image,
        :func:`corrkit.partial.source_without_counterpart`); None without a map."""
        m = self.display_map
        if m is None:
            return None
        if self._source_unmatched is None:
            from corrkit.partial import source_without_counterpart

            self._source_unmatched = source_without_counterpart(m, self.source.vertices)
        return self._source_unmatched

    def match_of_target(self, j: int) -> int | None:
        """Source vertex (cleaned) matched to target vertex ``j`` by the displayed map (None without a
        map, or where a partial map has no counterpart: ``-1``)."""
        m = self.display_map
        return None if m is None or int(m[j]) < 0 else int(m[j])

    def match_of_source(self, i: int) -> int | None:
        """Target vertex (cleaned) matched to source vertex ``i`` (inverse map / nearest preimage)."""
        inv = self.inverse()
        return None if inv is None or int(inv[i]) < 0 else int(inv[i])

    def file_index(self, side: int, clean_idx: int) -> int:
        """The file vertex index of cleaned vertex ``clean_idx`` on side 0 (source) or 1 (target)."""
        shape = self.source if side == 0 else self.target
        return int(shape.clean_to_file[int(clean_idx)])

    # --- landmarks --------------------------------------------------------------------------------
    @property
    def dirty(self) -> bool:
        """True when the landmarks differ from the last saved or loaded state."""
        return self._dirty

    def _key(self, lms: list[Landmark]) -> list[tuple[int, int, str]]:
        return [(lm.source, lm.target, lm.name) for lm in lms]

    def _update_dirty(self) -> None:
        d = self._key(self.landmarks) != self._key(self.saved_landmarks)
        if d != self._dirty:
            self._dirty = d
            self.events.dirty.emit(d)

    def replace_landmarks(self, lms: list[Landmark], select: int | None = None) -> None:
        """Set the landmark list and selection directly, outside the undo history (commands use it)."""
        self.landmarks = list(lms)
        if lms:
            self._next_uid = max(self._next_uid, max(lm.uid for lm in lms) + 1)
        uids = {lm.uid for lm in lms}
        self.selected_uid = select if select in uids else None
        self._update_dirty()
        self.events.landmarks.emit()
        self.events.selection.emit()

    def _push(self, after: list[Landmark], text: str, select: int | None) -> None:
        self.undo_stack.push(SetLandmarks(self, list(self.landmarks), after, text, select))

    def landmark_clean(self, side: int) -> np.ndarray:
        """Cleaned vertex indices of the landmarks on side 0 (source) or 1 (target)."""
        shape = self.source if side == 0 else self.target
        idx = np.array([lm.source if side == 0 else lm.target for lm in self.landmarks], dtype=np.int64)
        return shape.file_to_clean[idx] if len(idx) else idx

    def index_of(self, uid: int | None) -> int | None:
        """Row of the landmark with this uid."""
        for row, lm in enumerate(self.landmarks):
            if lm.uid == uid:
                return row
        return None

    def _used(self, side: int, file_idx: int, ignore_uid: int | None = None) -> Landmark | None:
        for lm in self.landmarks:
            if lm.uid != ignore_uid and (lm.source if side == 0 else lm.target) == file_idx:
                return lm
        return None

    def _fresh_name(self) -> str:
        used = {lm.name for lm in self.landmarks}
        k = 1
        while str(k) in used:
            k += 1
        return str(k)

    def add_landmark(self, source_clean: int, target_clean: int, name: str | None = None) -> Landmark:
        """Add a pair from cleaned vertex indices (undoable). Raises LandmarkError for a used vertex."""
        s, t = self.file_index(0, source_clean), self.file_index(1, target_clean)
        for side, v in ((0, s), (1, t)):
            other = self._used(side, v)
            if other is not None:
                raise LandmarkError(
                    f"{'source' if side == 0 else 'target'} vertex {v} already holds landmark {other.name!r}",
                    fix="Pick another vertex, or move or delete that landmark first.",
                )
        name = (name or "").strip() or self._fresh_name()
        if any(lm.name == name for lm in self.landmarks):
            name = self._fresh_name()
        lm = Landmark(s, t, name, self._next_uid)
        self._next_uid += 1
        self._push(self.landmarks + [lm], f"add landmark {name}", lm.uid)
        return lm

    def rename_landmark(self, uid: int, name: str) -> None:
        """Rename (undoable); names must be unique and non-empty."""
        name = name.strip()
        row = self.index_of(uid)
        if row is None:
            return
        if not name:
            raise LandmarkError("a landmark name cannot be empty", fix="Type a name.")
        if any(lm.name == name and lm.uid != uid for lm in self.landmarks):
            raise LandmarkError(f"another landmark is already named {name!r}", fix="Choose a unique name.")
        old = self.landmarks[row]
        if old.name == name:
            return
        after = list(self.landmarks)
        after[row] = replace(old, name=name)
        self._push(after, f"rename landmark {old.name} to {name}", uid)

    def move_landmark(self, uid: int, side: int, clean_idx: int) -> None:
        """Move one side of a landmark to another (cleaned) vertex (undoable)."""
        row = self.index_of(uid)
        if row is None:
            return
        v = self.file_index(side, clean_idx)
        other = self._used(side, v, ignore_uid=uid)
        if other is not None:
            raise LandmarkError(
                f"{'source' if side == 0 else 'target'} vertex {v} already holds landmark {other.name!r}",
                fix="Pick another vertex.",
            )
        old = self.landmarks[row]
        after = list(self.landmarks)
        after[row] = replace(old, source=v) if side == 0 else replace(old, target=v)
        self._push(after, f"move landmark {old.name} on the {'source' if side == 0 else 'target'}", uid)

    def delete_landmark(self, uid: int) -> None:
        """Delete a landmark (undoable)."""
        row = self.index_of(uid)
        if row is None:
            return
        after = [lm for lm in self.landmarks if lm.uid != uid]
        self._push(after, f"delete landmark {self.landmarks[row].name}", None)

    def set_landmarks(
        self,
        pairs_file: np.ndarray,
        names: list[str] | None = None,
        undoable: bool = True,
        text: str = "load landmarks",
    ) -> None:
        """Replace all landmarks by ``pairs_file (l, 2)`` of 0-based file indices.

        Checks the indices against both meshes (raises LandmarkError). Undoable unless asked not to
        (then the undo history is cleared).
        """
        from corrkit.landmarks import check_landmarks

        pairs = np.asarray(pairs_file, dtype=np.int64).reshape(-1, 2)
        check_landmarks(pairs, self.source.n_file_vertices, self.target.n_file_vertices)
        if (pairs < 0).any():
            raise LandmarkError("landmark indices must not be negative")
        for side, label in ((0, "source"), (1, "target")):
            u, c = np.unique(pairs[:, side], return_counts=True)
            if (c > 1).any():
                raise LandmarkError(f"{label} vertex {int(u[c > 1][0])} is used by more than one landmark")
        given = [(str(names[k]).strip() if names and k < len(names) and names[k] else "") for k in range(len(pairs))]
        taken = {n for n in given if n}
        out: list[Landmark] = []
        used: set[str] = set()
        uid, counter = self._next_uid, 1
        for k, (s, t) in enumerate(pairs):
            name = given[k]
            if not name or name in used:
                while str(counter) in taken or str(counter) in used:
                    counter += 1
                name = str(counter)
            used.add(name)
            out.append(Landmark(int(s), int(t), name, uid))
            uid += 1
        self._next_uid = uid
        if undoable:
            self._push(out, text, None)
        else:
            self.undo_stack.clear()
            self.replace_landmarks(out, None)

    def landmark_arrays(self) -> tuple[np.ndarray, list[str]]:
        """``(pairs (l, 2) file indices, names)`` of the current landmarks."""
        pairs = np.array([(lm.source, lm.target) for lm in self.landmarks], dtype=np.int64).reshape(-1, 2)
        return pairs, [lm.name for lm in self.landmarks]

    def mark_saved(self, path: Path | None = None, one_based: bool = False) -> None:
        """Record the current landmarks as saved (clears the dirty flag); ``path``: the file they are in
        now, 1-based if ``one_based``."""
        self.saved_landmarks = list(self.landmarks)
        if path is not None:
            self.landmark_path = Path(path)
            self.landmark_one_based = bool(one_based)
        self._update_dirty()

    def restore_landmarks(self, current: list[Landmark], saved: list[Landmark], path: Path | None,
                          one_based: bool = False) -> None:
        """Set landmarks and their saved snapshot directly (autosave restore; clears undo); ``path``
        the landmark file, 1-based if ``one_based``."""
        self.undo_stack.clear()
        self.saved_landmarks = list(saved)
        self.landmark_path = path
        self.landmark_one_based = bool(one_based) and path is not None
        uids = [lm.uid for lm in current + saved]
        self._next_uid = max([self._next_uid, *[u + 1 for u in uids]])
        self.replace_landmarks(current, None)

    def select(self, uid: int | None) -> None:
        """Select a landmark by uid (None clears)."""
        if uid != self.selected_uid:
            self.selected_uid = uid
            self.events.selection.emit()
