"""What the autosave keeps of a session, and how it is put back (plain Python).

The file itself (where it lives, atomic writes, reading it back) is :mod:`.autosave`. Here:
:func:`build_state` turns the landmarks and a :class:`ViewState` into the JSON-able dict that is
written; :func:`parse_state` checks a dict read back against the loaded meshes and returns an
:class:`AutosaveRestore`; :func:`restore_landmarks` decides which landmarks the session continues
with when the user also gave a landmark file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .model import Landmark, SessionModel


@dataclass
class ViewState:
    """The view settings that are autosaved: both cameras and the display options."""

    cameras: list[dict] = field(default_factory=list)
    linked: bool = True
    wireframe: bool = False
    shaded: bool = True
    color_mode: str = "correspondence"
    landmark_mode: bool = False


@dataclass
class AutosaveRestore:
    """An autosave that belongs to the loaded meshes, checked."""

    view: ViewState
    current: list[Landmark]
    saved: list[Landmark]
    landmark_path: Path | None
    unsaved: bool
    saved_at: str
    landmark_one_based: bool = False


def landmarks_to_state(items: list[Landmark]) -> list[dict]:
    """Landmarks as JSON-able dicts."""
    return [{"source": lm.source, "target": lm.target, "name": lm.name, "uid": lm.uid} for lm in items]


def landmarks_from_state(items) -> list[Landmark]:
    """Landmarks from :func:`landmarks_to_state` dicts (raises KeyError, TypeError or ValueError)."""
    return [Landmark(int(d["source"]), int(d["target"]), str(d["name"]), int(d["uid"])) for d in items or []]


def build_state(model: SessionModel, mesh_paths: tuple[Path, Path], view: ViewState) -> dict:
    """The autosave dict of the session: mesh paths and sizes, landmarks (current and saved), view."""
    return {
        "source": str(mesh_paths[0]),
        "target": str(mesh_paths[1]),
        "n_source_file_vertices": model.source.n_file_vertices,
        "n_target_file_vertices": model.target.n_file_vertices,
        "landmarks": landmarks_to_state(model.landmarks),
        "saved_landmarks": landmarks_to_state(model.saved_landmarks),
        "dirty": model.dirty,
        "landmark_path": str(model.landmark_path) if model.landmark_path else None,
        "landmark_one_based": model.landmark_one_based,
        "view": {
            "cameras": list(view.cameras),
            "linked": view.linked,
            "wireframe": view.wireframe,
            "shaded": view.shaded,
            "color_mode": view.color_mode,
            "landmark_mode": view.landmark_mode,
        },
    }


def belongs_to(data: dict, model: SessionModel) -> bool:
    """True when the autosave was written for meshes with the loaded vertex counts."""
    return (data.get("n_source_file_vertices"), data.get("n_target_file_vertices")) == (
        model.source.n_file_vertices,
        model.target.n_file_vertices,
    )


def parse_state(data: dict, model: SessionModel) -> AutosaveRestore:
    """Check an autosave dict of the loaded pair (see :func:`belongs_to`).

    Raises KeyError, TypeError or ValueError when it is damaged (landmarks out of range included).
    """
    v = data.get("view", {})
    view = ViewState(
        cameras=list(v.get("cameras", [])),
        linked=bool(v.get("linked", True)),
        wireframe=bool(v.get("wireframe", False)),
        shaded=bool(v.get("shaded", True)),
        color_mode=str(v.get("color_mode", "correspondence")),
        landmark_mode=bool(v.get("landmark_mode", False)),
    )
    current, saved = landmarks_from_state(data.get("landmarks")), landmarks_from_state(data.get("saved_landmarks"))
    for lm in current + saved:
        if not (0 <= lm.source < model.source.n_file_vertices and 0 <= lm.target < model.target.n_file_vertices):
            raise ValueError("landmark index out of range")
    lm_path = Path(data["landmark_path"]) if data.get("landmark_path") else None
    return AutosaveRestore(view, current, saved, lm_path, bool(data.get("dirty")), str(data.get("saved_at", "?")),
                           bool(data.get("landmark_one_based", False)))


def restore_landmarks(
    restore: AutosaveRestore,
    model: SessionModel,
    explicit: list[Path] | None,
    ask: Callable[[str], bool],
) -> str | None:
    """Put the autosaved landmarks back; returns a note for the user, or None.

    Without ``explicit`` landmark files the autosave's landmarks (and their saved snapshot) come
    back. With them, the given files win unless the autosave holds *unsaved* edits that differ:
    then ``ask(question)`` decides.
    """
    current = restore.current
    if explicit:
        key_now = [(lm.source, lm.target, lm.name) for lm in model.landmarks]
        key_auto = [(lm.source, lm.target, lm.name) for lm in current]
        if restore.unsaved and key_now != key_auto:
            question = (
                f"The autosave from {restore.saved_at} has {len(current)} unsaved landmarks for this pair. "
                f"Restore them instead of the {len(model.landmarks)} landmarks from {explicit[0].name}?"
            )
            if ask(question):
                model.restore_landmarks(current, model.saved_landmarks, model.landmark_path, model.landmark_one_based)
                return f"{len(current)} unsaved landmarks (instead of {explicit[0].name})"
        return None
    model.restore_landmarks(current, restore.saved, restore.landmark_path, restore.landmark_one_based)
    if current:
        return f"{len(current)} {'unsaved ' if restore.unsaved else ''}landmark{'s' if len(current) > 1 else ''}"
    return None
