"""The window's autosave: written a second after the last change, put back when a pair is loaded.

:class:`Autosaver` reads the window's view state (cameras, display options, colour mode, landmark
mode) and the session's landmarks, and writes them with :mod:`.autosave` through
:mod:`.session_state`; on load it restores what belongs to the loaded meshes.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PySide6.QtCore import QTimer

from corrkit.errors import CorrkitError

from . import autosave as _autosave
from .session_state import ViewState, belongs_to, build_state, parse_state, restore_landmarks


class Autosaver:
    """Debounced autosave of one :class:`~.main_window.MainWindow` (``enabled=False``: neither read nor write)."""

    delay_ms = 1000

    def __init__(self, window, enabled: bool = True):
        self.window = window
        self.enabled = enabled
        self.closing = False
        self.timer = QTimer(window)
        self.timer.setSingleShot(True)
        self.timer.setInterval(self.delay_ms)
        self.timer.timeout.connect(self.write)

    def file(self) -> Path | None:
        """Where this pair's autosave lives (see :mod:`corrkit_app.autosave`)."""
        paths = self.window.loader.session_paths
        return None if paths is None else _autosave.autosave_path(*paths)

    def schedule(self) -> None:
        """Write a moment from now (many changes in a row give one write)."""
        if self.enabled and self.window.loader.session_paths is not None and not self.closing:
            self.timer.start()

    def view_state(self) -> ViewState:
        """Cameras and display options as the autosave keeps them."""
        w = self.window
        a = w.actions
        return ViewState(
            cameras=[v.camera.relative_state() for v in w.views],
            linked=a["link"].isChecked(),
            wireframe=a["wire"].isChecked(),
            shaded=a["lit"].isChecked(),
            color_mode=w.colouring.mode,
            landmark_mode=w.interaction.landmark_mode,
        )

    def state(self) -> dict:
        """Landmarks and view state as JSON-able data."""
        return build_state(self.window.model, self.window.loader.session_paths, self.view_state())

    def write(self) -> None:
        """Write the autosave file now (no-op without a pair or when disabled)."""
        self.timer.stop()
        w = self.window
        if not self.enabled or w.loader.session_paths is None or not w.model.has_pair:
            return
        try:
            _autosave.write_autosave(self.file(), self.state())
        except (CorrkitError, OSError) as exc:  # atomicio reports a full disk or a bad folder as OutputError
            w.dialogs.note("warning", f"autosave failed: {exc}")
            w.status(f"Autosave failed: {exc}")

    def close(self) -> None:
        """Last write; nothing is scheduled afterwards."""
        self.closing = True
        self.write()

    def restore(self, explicit_landmarks: list[Path] | None, session=None) -> str | None:
        """Put back the view and the landmarks of the loaded pair's autosave, if it has one.

        Returns a sentence saying what was restored (None when nothing was). Landmark mode is
        never restored: the session comes back exploring, and the sentence says so when the
        autosave had it on. With ``session`` (a :class:`corrkit.session` file being opened) its
        landmarks and map win: the autosave's differing unsaved landmarks are written to a pair
        file beside the autosave (its next write would lose them), and the sentence names it.
        """
        if not self.enabled:
            return None
        w = self.window
        path = self.file()
        try:
            data = _autosave.read_autosave(path) if path is not None else None
        except _autosave.AutosaveDamaged as exc:  # kept aside; the pair starts fresh
            w.dialogs.warning(str(exc))
            return
        if not data:
            return None
        if not belongs_to(data, w.model):
            w.dialogs.note("info", f"autosave {path} belongs to other meshes; ignored")
            return None
        try:
            restored = parse_state(data, w.model)
        except (KeyError, TypeError, ValueError) as exc:
            w.dialogs.note("warning", f"autosave {path} is damaged ({exc}); ignored")
            return None
        parts = self.apply_view_state(restored.view)
        if session is not None:
            note = self._keep_unsaved(restored, session, path)
        else:
            note = restore_landmarks(restored, w.model, explicit_landmarks, w.dialogs.yes_no)
        if note:
            parts.insert(0, note)
        text = f"Restored from the autosave of {restored.saved_at}: " + ", ".join(parts) + "."
        if restored.view.landmark_mode:
            text += " Landmark mode is off (press L to place landmarks)."
        if note and session is None and w.model.landmarks and w.model.p2p is None:  # maps are not autosaved
            text += " Their map is not kept: Re-match now (Ctrl+R) computes it."
        w.dialogs.note("info", f"{text} ({path})")
        return text

    def _keep_unsaved(self, restored, session, path: Path) -> str | None:
        """The autosave's unsaved landmarks, when they differ from the opened session's, kept in a pair file."""
        keys = [(lm.source, lm.target) for lm in restored.current]
        if not restored.unsaved or keys == [tuple(int(i) for i in row) for row in session.landmarks]:
            return None
        from .files import write_landmark_file

        kept = path.with_name(f"{path.stem}.unsaved-{time.strftime('%Y%m%d-%H%M%S')}.txt")
        try:
            write_landmark_file(kept, np.array(keys, dtype=np.int64).reshape(-1, 2),
                                [lm.name for lm in restored.current])
        except (CorrkitError, OSError) as exc:  # atomicio raises OutputError, a CorrkitError
            # a rename needs no free space: the autosave itself keeps them, out of the next write's way
            moved = _autosave.keep_aside(path, "unsaved")
            if moved is None:
                return f"the autosave's {len(keys)} unsaved landmarks were not restored and could not be kept ({exc})"
            return (f"not the autosave's {len(keys)} unsaved landmarks: the session's {len(session.landmarks)} are "
                    f"shown; a pair file could not be written ({exc}), so the autosave holding them was renamed "
                    f"to {moved}")
        return (f"not the autosave's {len(keys)} unsaved landmarks: the session's {len(session.landmarks)} are "
                f"shown; those are kept in {kept} (File > Load landmarks)")

    def apply_view_state(self, view: ViewState) -> list[str]:
        """Cameras, linking, wireframe, shading and colour mode from ``view``; returns what was set, in words.

        Landmark mode is not restored (a click after a restart explores, it does not place a landmark).
        """
        w = self.window
        for cam_state, v in zip(view.cameras, w.views, strict=False):
            v.camera.set_relative_state(cam_state)
            v.request_render()
        a = w.actions
        a["link"].blockSignals(True)
        a["link"].setChecked(view.linked)
        a["link"].blockSignals(False)
        a["wire"].setChecked(view.wireframe)
        a["lit"].setChecked(view.shaded)
        parts = ["the cameras" if view.cameras else "", "" if view.linked else "unlinked cameras",
                 "wireframe" if view.wireframe else "", "" if view.shaded else "flat colours"]
        if view.color_mode != "correspondence" and w.colouring.available(view.color_mode):
            w.colouring.set_mode(view.color_mode)
            parts.append(f"{view.color_mode} colours")
        return [p for p in parts if p]
