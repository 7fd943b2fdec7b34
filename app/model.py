"""The session model: the shape pair, the current map, ground truth and landmarks with undo.

Views observe a :class:`SessionModel` through its signals and never own its data; a pipeline panel
(app part 2) only needs :meth:`SessionModel.set_map`. Landmark indices are stored as 0-based
**file** vertex indices (the files' own vertex order); ``landmark_clean`` translates them to the
cleaned vertices the views show. Every landmark edit is a command on :attr:`undo_stack`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoCommand, QUndoStack

from corrkit.errors import LandmarkError, MapError


@dataclass(frozen=True)
class Landmark:
    """A landmark pair: 0-based file vertex indices on source and target, a name and a colour id."""

    source: int
    target: int
    name: str
    uid: int


@dataclass
class GroundTruth:
    """Known correspondences: target vertex ``target[k]`` matches source vertex ``source[k]``.

    Cleaned vertex indices. ``dense`` is a full map over target vertices when the ground truth
    covers every target vertex (a map file, or ``.vts`` files that list all vertices).
    """

    target: np.ndarray
    source: np.ndarray
    label: str
    dense: np.ndarray | None = None
    _lookup: dict = field(default_factory=dict, repr=False)

    def source_for_target(self, j: int) -> int | None:
        """The true source vertex of target vertex ``j``, or None when ``j`` has no ground truth."""
        if self.dense is not None:
            return int(self.dense[j])
        if not self._lookup:
            self._lookup.update({int(t): int(s) for t, s in zip(self.target, self.source, strict=True)})
        return self._lookup.get(int(j))


class _SetLandmarks(QUndoCommand):
    def __init__(
        self, model: SessionModel, before: list[Landmark], after: list[Landmark], text: str, select: int | None
    ):
        super().__init__(text)
        self.model, self.before, self.after, self.select = model, before, after, select
        self.select_before = model.selected_uid

    def redo(self):
        self.model._apply_landmarks(self.after, self.select)

    def undo(self):
        self.model._apply_landmarks(self.before, self.select_before)


class SessionModel(QObject):
    """Shapes, map, ground truth and landmarks of one session; emits a signal for each change."""

    pairChanged = Signal()
    mapChanged = Signal()
    groundTruthChanged = Signal()
    landmarksChanged = Signal()
    selectionChanged = Signal()
    dirtyChanged = Signal(bool)

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self.source = None
        self.target = None
        self.p2p: np.ndarray | None = None
        self.map_label = ""
        self.gt: GroundTruth | None = None
        self.landmarks: list[Landmark] = []
        self.saved_landmarks: list[Landmark] = []
        self.landmark_path: Path | None = None
        self.selected_uid: int | None = None
        self.undo_stack = QUndoStack(self)
        self._next_uid = 1
        self._inverse: np.ndarray | None = None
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
        self.undo_stack.clear()
        self.landmarks, self.saved_landmarks, self.landmark_path = [], [], None
        self.selected_uid = None
        self._next_uid = 1
        self._update_dirty()
        self.pairChanged.emit()
        self.mapChanged.emit()
        self.groundTruthChanged.emit()
        self.landmarksChanged.emit()
        self.selectionChanged.emit()

    def set_map(self, p2p: np.ndarray | None, label: str = "") -> None:
        """Set the current pointwise map (cleaned indices, ``p2p[j]`` = source of target ``j``)."""
        if p2p is not None:
            p2p = np.asarray(p2p, dtype=np.int64)
            if self.target is None or len(p2p) != self.target.n_vertices:
                raise MapError("the map does not have one entry per target vertex")
            if len(p2p) and (p2p.min() < 0 or p2p.max() >= self.source.n_vertices):
                raise MapError("the map refers to source vertices that do not exist")
        self.p2p, self.map_label, self._inverse = p2p, label if p2p is not None else "", None
        self.mapChanged.emit()

    def set_ground_truth(self, gt: GroundTruth | None) -> None:
        """Set (or clear) the ground truth."""
        self.gt = gt
        if self.p2p is None:
            self._inverse = None
        self.groundTruthChanged.emit()
        self.mapChanged.emit()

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
            from .picking import inverse_map

            self._inverse = inverse_map(m, self.source.vertices)
        return self._inverse

    def match_of_target(self, j: int) -> int | None:
        """Source vertex (cleaned) matched to target vertex ``j`` by the displayed map."""
        m = self.display_map
        return None if m is None else int(m[j])

    def match_of_source(self, i: int) -> int | None:
        """Target vertex (cleaned) matched to source vertex ``i`` (inverse map / nearest preimage)."""
        inv = self.inverse()
        return None if inv is None else int(inv[i])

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
            self.dirtyChanged.emit(d)

    def _apply_landmarks(self, lms: list[Landmark], select: int | None) -> None:
        self.landmarks = list(lms)
        if lms:
            self._next_uid = max(self._next_uid, max(lm.uid for lm in lms) + 1)
        uids = {lm.uid for lm in lms}
        self.selected_uid = select if select in uids else None
        self._update_dirty()
        self.landmarksChanged.emit()
        self.selectionChanged.emit()

    def _push(self, after: list[Landmark], text: str, select: int | None) -> None:
        self.undo_stack.push(_SetLandmarks(self, list(self.landmarks), after, text, select))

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

    def _to_file(self, side: int, clean_idx: int) -> int:
        shape = self.source if side == 0 else self.target
        return int(shape.clean_to_file[int(clean_idx)])

    def add_landmark(self, source_clean: int, target_clean: int, name: str | None = None) -> Landmark:
        """Add a pair from cleaned vertex indices (undoable). Raises LandmarkError for a used vertex."""
        s, t = self._to_file(0, source_clean), self._to_file(1, target_clean)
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
        v = self._to_file(side, clean_idx)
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
            self._apply_landmarks(out, None)

    def landmark_arrays(self) -> tuple[np.ndarray, list[str]]:
        """``(pairs (l, 2) file indices, names)`` of the current landmarks."""
        pairs = np.array([(lm.source, lm.target) for lm in self.landmarks], dtype=np.int64).reshape(-1, 2)
        return pairs, [lm.name for lm in self.landmarks]

    def mark_saved(self, path: Path | None = None) -> None:
        """Record the current landmarks as saved (clears the dirty flag)."""
        self.saved_landmarks = list(self.landmarks)
        if path is not None:
            self.landmark_path = Path(path)
        self._update_dirty()

    def restore_landmarks(self, current: list[Landmark], saved: list[Landmark], path: Path | None) -> None:
        """Set landmarks and their saved snapshot directly (autosave restore; clears undo)."""
        self.undo_stack.clear()
        self.saved_landmarks = list(saved)
        self.landmark_path = path
        uids = [lm.uid for lm in current + saved]
        self._next_uid = max([self._next_uid, *[u + 1 for u in uids]])
        self._apply_landmarks(current, None)

    def select(self, uid: int | None) -> None:
        """Select a landmark by uid (None clears)."""
        if uid != self.selected_uid:
            self.selected_uid = uid
            self.selectionChanged.emit()
