"""The matching workbench of the main window: pipeline dock, live plot, runs, export, sessions and
"Copy as command".

:class:`Workbench` is composed with the window by :func:`corrkit_app.build.build_app`. It adds

- the **Pipeline** dock (:class:`~.pipeline_panel.PipelinePanel`); the **Pipeline** menu (Run F5,
  Step F6, Pause, Resume, Cancel, Reset) comes from the action table (:mod:`.actions`);
- the live plot (:class:`~.plot_panel.PlotPanel`) as a third pane beside the two views;
- the **Export** menu: everything, or one exporter plugin at a time (``corrkit.export``, the same
  code as ``corrkit match --export`` and ``corrkit export``), sessions, and *Copy as command*;
- **File > Open session…**, which restores meshes, landmarks, plugin settings, the map and the
  metric curves, and refuses a session whose mesh files changed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from PySide6.QtCore import Qt
from PySide6.QtGui import QGuiApplication

from corrkit.errors import CorrkitError
from corrkit.thread_warnings import thread_warnings

from .pipeline_panel import PipelinePanel
from .plot_panel import PlotPanel
from .run_controller import IDLE
from .run_settings import RunSettings


class Workbench:
    """The pipeline, plot, export and session features of one main window."""

    def __init__(self, window, app):
        self.window = window
        self.model = app.session
        self.loader = app.loader
        self.colouring = app.colouring
        self.controller = app.runs
        self.panel = PipelinePanel()
        self.plot = PlotPanel()
        self.actions = None  # the ActionSet, attached by build_app
        self.one_based = False
        self.last_command = ""
        self.extra_rows: list[dict[str, Any]] = []  # metric rows restored from a session
        self._map_owner: tuple[int, Any, RunSettings | None] | None = None  # (id(p2p), C, settings)
        self._pending_session = None
        self._run_notes: tuple[int, list[str], str | None] = (0, [], None)  # (run, warnings, start hint)
        self._final_of_run = 0  # the run whose final map was shown last
        window.splitter.addWidget(self.plot)
        window.splitter.setStretchFactor(0, 4)
        window.splitter.setStretchFactor(1, 4)
        window.splitter.setStretchFactor(2, 3)
        window.splitter.setSizes([1000, 1000, 750])
        self.dock = window.add_dock("Pipeline", self.panel, Qt.DockWidgetArea.RightDockWidgetArea)
        # one dock column (tabs: Pipeline, Landmarks) leaves the views and the plot their width
        window.tabifyDockWidget(window.landmark_dock, self.dock)
        self.dock.raise_()
        window.add_close_hook(self.shutdown)
        self._wire()

    def attach_actions(self, actions) -> None:
        """Take the :class:`~.actions.ActionSet` built from the table."""
        self.actions = actions
        self._update_buttons()

    def _wire(self) -> None:
        p, c, m = self.panel, self.controller, self.model
        p.runRequested.connect(self.run)
        p.stepRequested.connect(self.step)
        p.pauseRequested.connect(c.pause)
        p.resumeRequested.connect(c.resume)
        p.cancelRequested.connect(self.cancel)
        p.resetRequested.connect(self.reset)
        p.reinitRequested.connect(self.reinitialise)
        p.copyCommandRequested.connect(self.copy_command)
        p.savePresetRequested.connect(self.ask_save_preset)
        p.loadPresetRequested.connect(self.ask_load_preset)
        ev = c.events
        ev.run_started.connect(self._on_run_started)
        ev.init_ready.connect(self._on_init_ready)
        ev.step_applied.connect(self._on_step)
        ev.run_finished.connect(self._on_finished)
        ev.run_cancelled.connect(self._on_cancelled)
        ev.run_failed.connect(self._on_failed)
        ev.note.connect(self._on_note)
        ev.warnings.connect(self._on_warnings)
        ev.mode.connect(self._update_buttons)
        ev.stale.connect(self._on_stale)
        m.events.pair.connect(self._on_pair_changed)
        m.events.ground_truth.connect(self._on_ground_truth)
        m.events.map.connect(self._on_map_changed)
        self.loader.events.loaded.connect(self._on_loaded)

    def _on_ground_truth(self) -> None:
        self.plot.set_ground_truth(self.model.gt is not None)

    def _update_buttons(self, *_) -> None:
        c = self.controller
        self.panel.set_mode(c.mode, self.model.has_pair, c.last is not None or c.init_cache is not None)
        if self.actions is None:
            return
        p = self.panel
        for key, button in (("run", p.run_button), ("step", p.step_button), ("pause", p.pause_button),
                            ("resume", p.resume_button), ("cancel_run", p.cancel_button),
                            ("reset_run", p.reset_button)):
            self.actions[key].setEnabled(button.isEnabled())

    # ------------------------------------------------------------------------------------------
    # running
    # ------------------------------------------------------------------------------------------
    def _guard(self, fn, *args):
        try:
            return fn(*args)
        except CorrkitError as exc:
            self.window.show_error(str(exc))
        return None

    def run(self) -> int | None:
        """Run (or resume) the pipeline with the panel's settings (a running re-match stops: the run replaces it)."""
        c = self.controller
        if c.active is not None:
            return self._guard(c.run)
        self.window.app.correction.cancel()
        return self._guard(lambda: c.run(self.panel.settings()))

    def step(self) -> int | None:
        """One step with the panel's settings (a new run starts with the initial map)."""
        c = self.controller
        if c.active is not None:
            return self._guard(c.step)
        self.window.app.correction.cancel()
        return self._guard(lambda: c.step(self.panel.settings()))

    def set_plot_visible(self, on: bool) -> None:
        """View > Live plot: show or hide the plot beside the views (hidden, the views share its width)."""
        self.plot.setVisible(bool(on))

    def cancel(self) -> None:
        """Cancel the run; the last completed map stays."""
        self.controller.cancel()

    def pause(self) -> None:
        """Stop after the step in progress."""
        self.controller.pause()

    def resume(self) -> None:
        """Continue a paused run to the end."""
        self.controller.resume()

    def reset(self) -> None:
        """Cancel and show the initial map again."""
        self.controller.reset()
        self.panel.status_label.setText("Reset: showing the initial map; Run or Step starts a new run.")
        self._update_buttons()

    def reinitialise(self) -> int | None:
        """Re-run the initial map with the current landmarks (one Step of a new run)."""
        return self._guard(lambda: self.controller.reinitialise(self.panel.settings()))

    def _on_run_started(self, run_id: int, settings: RunSettings) -> None:
        self.plot.begin_run(run_id, settings.label)
        cached = self.controller.active is not None and self.controller.active.init is not None
        what = "refining from the last initial map" if cached else "computing the initial map"
        self.panel.status_label.setText(f"Run {run_id} ({settings.label}): {what}…")
        self.window.status(f"Run {run_id} ({settings.label}): {what}…")
        self._update_buttons()

    def _on_init_ready(self, run_id: int, init, seconds: float) -> None:
        self.panel.status_label.setText(f"Run {run_id}: initial map ({init.C.shape[0]}×{init.C.shape[1]}) "
                                        f"in {seconds:.2f} s; refining…")

    def _on_note(self, run_id: int, text: str) -> None:
        line = f"Run {run_id}: {text}…"
        self.panel.status_label.setText(line)
        self.window.status(line)

    def _on_warnings(self, run_id: int, texts: list[str]) -> None:
        """A run's warnings (a ShapeWarning from its initial map) in the banner, as a load's and a re-match's are."""
        w = self.window
        for line in (t for t in texts if ("warning", t) not in w.messages):
            w.dialogs.note("warning", line)
        hint = self._run_notes[2] if self._run_notes[0] == run_id else None
        self._run_notes = (run_id, list(texts), hint)
        self._show_run_notes()

    def _hint_start(self, res) -> None:
        """After a start of low mean confidence, the banner says to add landmarks (:mod:`.start_hint`)."""
        from .start_hint import start_hint

        hint = start_hint(res.metrics.get("confidence"), len(self.model.landmarks))
        if hint is not None:
            texts = self._run_notes[1] if self._run_notes[0] == res.run_id else []
            self._run_notes = (res.run_id, texts, hint)
            self._show_run_notes()

    def _drop_start_hint(self, run_id: int) -> None:
        """The map shown is no longer the refinement of the start the hint spoke of (its confidence unknown)."""
        if self._run_notes[0] == run_id and self._run_notes[2] is not None:
            self._run_notes = (run_id, self._run_notes[1], None)
            if self._run_notes[1]:
                self._show_run_notes()
            else:  # the hint was the run's only note
                self.window.banner.dismiss()

    def _show_run_notes(self) -> None:
        run_id, texts, hint = self._run_notes
        lines = texts + ([hint] if hint else [])
        n = len(lines)
        self.window.banner.show_messages("warning", f"Run {run_id}, with {n} note{'s' if n > 1 else ''}:", lines)

    def _on_step(self, res) -> None:
        st = res.state
        self._map_owner = (id(self.model.p2p), st.C, self.controller.last_settings)
        self.plot.add_point(res.run_id, res.metrics)
        ui = self.controller.ui_seconds[-1] * 1000 if self.controller.ui_seconds else None
        self.panel.show_step(st.k, st.step, float(st.seconds), ui)
        what = "initial map" if st.step == 0 else f"step {st.step}"
        if st.step == 0:
            self._hint_start(res)
        elif st.final and self._final_of_run == res.run_id:
            self._drop_start_hint(res.run_id)  # a second final map: cloud_normals choose kept its other match
        if st.final:
            self._final_of_run = res.run_id
        err_text = res.mean_error_text()
        text = f"Run {res.run_id}: {what}, k = {st.k}" + (f", {err_text}" if err_text else "")
        self.panel.status_label.setText(text)
        self.window.status(text)
        self._update_buttons()

    def _on_finished(self, run_id: int, last) -> None:
        text = f"Run {run_id} finished"
        if last is not None:
            text += f" after {last.state.step} steps (k = {last.state.k})"
            if last.errors is not None:
                auc = self.plot.set_cqc(run_id, last.errors)
                text += f"; {last.mean_error_text()}, CQC AUC {auc:.3f}"
        self.panel.status_label.setText(text + ".")
        self.window.status(text + ".")
        self.window.show_result(text + ".")
        self._update_buttons()

    def _on_cancelled(self, run_id: int, last) -> None:
        if last is not None:
            text = f"Run {run_id} cancelled; the map of step {last.state.step} (k = {last.state.k}) is kept."
        else:
            text = f"Run {run_id} cancelled before its first step."
        self.panel.status_label.setText(text)
        self.window.status(text)
        self.window.show_result(text)
        self._update_buttons()

    def _on_failed(self, run_id: int, message: str) -> None:
        self.panel.status_label.setText(f"Run {run_id} failed: {message}")
        self.window.show_result(f"Run {run_id} failed: {message}")
        self._update_buttons()
        self.window.show_error(message)

    def _on_stale(self, stale: bool) -> None:
        if self.window.app.correction.auto:
            stale = False  # the edit is being re-matched (Correction)
        self.panel.set_stale(stale)
        m = self.model
        if stale and m.p2p is not None and "stale" not in m.map_label:
            m.set_map_label(f"{m.map_label} (stale: landmarks changed)")
        if stale:
            self.window.status("Landmarks changed: the map is stale. Re-run the initial map (Pipeline panel).")

    def _on_pair_changed(self) -> None:
        self.window.show_result("")
        self._map_owner = None
        self.extra_rows = []
        self.controller.history = []
        self.plot.clear_all()
        self.panel.set_stale(False)
        self.panel.status_label.setText("Choose the methods, then Run (F5) or Step (F6).")
        self._update_buttons()

    def _on_map_changed(self) -> None:
        if self._map_owner is not None and self._map_owner[0] != id(self.model.p2p):
            self._map_owner = None

    def shutdown(self) -> None:
        """Stop any run (the window is closing)."""
        self.controller.shutdown()

    @property
    def idle(self) -> bool:
        """True when no run is active."""
        return self.controller.mode == IDLE and self.controller.active is None

    # ------------------------------------------------------------------------------------------
    # presets
    # ------------------------------------------------------------------------------------------
    def ask_save_preset(self) -> None:
        """Pipeline > Save preset."""
        p = self.window.dialogs.save_file("Save preset", "corrkit_preset.json", "Presets (*.json)")
        if p:
            self._guard(self.panel.save_preset, p)

    def ask_load_preset(self) -> None:
        """Pipeline > Load preset."""
        p = self.window.dialogs.open_file("Load preset", "", "Presets (*.json);;All files (*)")
        if p:
            self._guard(self.panel.load_preset, p)

    # ------------------------------------------------------------------------------------------
    # export
    # ------------------------------------------------------------------------------------------
    def set_one_based(self, on: bool) -> None:
        """Text map files list 1-based indices (Export menu option)."""
        self.one_based = bool(on)

    def bundle(self):
        """The current result as a :class:`corrkit.export.MatchBundle`."""
        from corrkit.export import MatchBundle

        m = self.model
        if not m.has_pair:
            raise CorrkitError("no shapes are loaded", fix="Open a pair first (File > Open pair).")
        if m.p2p is None:
            raise CorrkitError("there is no map to export yet",
                               fix="Run the pipeline, or load a map (File > Load map).")
        C, settings = None, None
        if self._map_owner is not None and self._map_owner[0] == id(m.p2p):
            _, C, settings = self._map_owner
        if settings is None:
            settings = self.panel.settings()
        pairs, names = m.landmark_arrays()
        gt_paths, req = self.loader.gt_paths, self.loader.request
        return MatchBundle(
            m.source, m.target, m.p2p, C, pairs, names, settings.initialiser, dict(settings.init_params),
            settings.refiner, dict(settings.refine_params), self.extra_rows + list(self.controller.history),
            source_colors=self.colouring.source_colors,
            ground_truth=tuple(gt_paths),
            keep_largest_component=req is not None and req.keep_largest_component,
            min_component=req.min_component if req is not None else None,
            cloud_normals=settings.cloud_normals,
        )

    def export_params(self) -> dict[str, dict[str, Any]]:
        """The exporters' parameters the Export menu sets (index base, the metrics' x axis)."""
        return {"maps": {"one_based": self.one_based}, "metrics": {"x": self.plot.x_key}}

    def export_to(self, folder, names: list[str] | None = None) -> list[Path]:
        """Run exporters (all with data, or ``names``) into ``folder`` now (the menu: on a worker); returns files."""
        from .export_task import finish_export, write_exports

        bundle = self.bundle()
        files, notes = write_exports(bundle, folder, names, self.export_params())
        return finish_export(self, folder, files, bundle if names is None else None, notes)

    def _ask_folder(self) -> str:
        return self.window.dialogs.folder("Export into folder", self.loader.start_dir() or ".")

    def ask_export_all(self) -> None:
        """Export > Everything."""
        self.ask_export(None)

    def ask_export(self, names: list[str] | None) -> None:
        """Export > one exporter (or all): asks for a folder."""
        from .export_task import start_export

        folder = self._ask_folder()
        if folder:
            self._guard(start_export, self, folder, names)

    # ------------------------------------------------------------------------------------------
    # sessions
    # ------------------------------------------------------------------------------------------
    def save_session(self, path) -> Path:
        """Write the session file (mesh paths and hashes, landmarks, settings, map, C, metrics)."""
        from corrkit.export import write_session

        with thread_warnings() as notes:  # a ground-truth file gone since the load: saved without it
            out = write_session(path, self.bundle())
        for note in notes:
            self.window.show_warning(note)
        self.window.status(f"Session saved to {out}" + (f", with {len(notes)} warning(s)." if notes else "."))
        return out

    def ask_save_session(self) -> None:
        """Export > Save session."""
        m = self.model
        default = Path(self.loader.start_dir() or ".") / f"{m.source.name}--{m.target.name}_session.json"
        p = self.window.dialogs.save_file("Save session", str(default), "corrkit sessions (*.json)")
        if p:
            self._guard(self.save_session, p)

    def ask_open_session(self) -> None:
        """File > Open session."""
        p = self.window.dialogs.open_file("Open session", self.loader.start_dir(),
                                          "corrkit sessions (*.json);;All files (*)")
        if p:
            self.open_session(p)

    def open_session(self, path) -> int | None:
        """Check a session file and load its meshes; the rest is applied once they are loaded.

        A session whose mesh files changed is refused with a dialog (nothing is loaded).
        """
        from corrkit.export import read_session

        session = self._guard(read_session, path)
        if session is None:
            return None
        self.controller.cancel()
        self._pending_session = session
        # the session's map refers to its meshes cleaned as they were when it was saved
        return self.window.open_pair(session.source, session.target,
                                     gt=list(session.ground_truth) or None,
                                     keep_largest_component=session.keep_largest_component,
                                     min_component=session.min_component)

    @property
    def pending_session(self):
        """The session file being opened when the pair just loaded is its pair (its landmarks and map
        follow), else None: a pair opened meanwhile cancelled the session's load."""
        s, m = self._pending_session, self.model
        if s is None or not m.has_pair or m.source.path is None:
            return None
        if Path(m.source.path).resolve() != s.source or Path(m.target.path).resolve() != s.target:
            return None
        return s

    def _on_loaded(self, _result=None) -> None:
        s, self._pending_session = self.pending_session, None
        if s is None:
            return
        m = self.model
        try:
            from corrkit.mapio import p2p_from_file_order

            m.set_landmarks(s.landmarks, s.landmark_names, undoable=False)
            m.mark_saved(None)
            preset = {"initialiser": {"name": s.initialiser, "params": s.init_params},
                      "refiner": {"name": s.refiner, "params": s.refine_params}}
            if s.cloud_normals is not None:  # a cloud pair's session: re-match as its map was made
                preset["cloud_normals"] = s.cloud_normals
            self.panel.apply_preset(preset, source=str(s.path))
            settings = self.panel.settings()
            if s.p2p_file is not None:
                m.set_map(p2p_from_file_order(s.p2p_file, m.source, m.target), f"session {s.path.name}")
                self._map_owner = (id(m.p2p), s.C, settings)
            self.extra_rows = [dict(r) for r in s.metrics]
            self.plot.load_rows(self.extra_rows)
            if self.extra_rows:
                self.controller.next_run_id = max(self.controller.next_run_id,
                                                  max(int(r["run"]) for r in self.extra_rows) + 1)
            for note in s.notes:
                self.window.show_warning(note)
            text = f"Session {s.path.name} restored (saved by corrkit {s.corrkit_version})."
            self.window.status(text)  # the result line keeps it when a later message takes the status bar
            self.window.show_result(text)
            self.panel.status_label.setText(text)
        except CorrkitError as exc:
            self.window.show_error(str(exc))
        self._update_buttons()

    # ------------------------------------------------------------------------------------------
    # batch command
    # ------------------------------------------------------------------------------------------
    def command(self) -> str:
        """The ``corrkit match …`` line that reproduces the current settings (:func:`.match_command.match_command`)."""
        from .match_command import match_command

        return match_command(self.model, self.panel.settings(), self.loader.gt_paths, self.one_based)

    def copy_command(self) -> str | None:
        """Put :meth:`command` on the clipboard (and show it in the status bar)."""
        cmd = self._guard(self.command)
        if cmd is None:
            return None
        self.last_command = cmd
        QGuiApplication.clipboard().setText(cmd)
        self.window.status(f"Copied: {cmd}")
        return cmd
