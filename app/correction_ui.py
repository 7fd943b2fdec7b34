"""The correction workflow in the window: Suggest landmark, re-match after edits, what the user is told.

:class:`CorrectionUI` connects the plain-Python :class:`~.correction.Correction` to the window:

- **Suggest landmark** (Edit menu, toolbar, the landmark panel's button; key S): the next target
  vertex where one more landmark pair would help most. The target view turns to look straight at
  it and the source view at the point the map sends it to now, so the likely match is in view (a
  linked source camera given the target's turn showed it in 19 of 30 training suggestions, this in
  26), a magenta marker labelled "?" shows it, and the next click on the source completes the pair
  (:meth:`~.interaction.Interaction.suggest`); the new pair then re-matches the map;
- **Re-match after edits** (Pipeline menu, a toggle, on by default) and **Re-match now**;
- the status bar and the pipeline panel say what a re-match is doing; the progress bar and its
  Cancel button follow the re-match task.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .interaction import TARGET

#: The status bar's left message once a re-match is done (its result is on the right).
NEXT_STEP = "Map updated. S: where one more landmark helps most; Ctrl+Z: undo the edit with its map."


class CorrectionUI:
    """Suggestions and re-matching for one :class:`~.main_window.MainWindow`."""

    def __init__(self, window, app, workbench=None):
        self.window = window
        self.app = app
        self.correction = app.correction
        self.workbench = workbench
        self.actions = None
        self._waiting_for_suggestion = False
        self._told = None  # the job whose confidence the status line reported
        self._warned: tuple | None = None  # (job id, count) of the warnings the banner shows
        self._pending_export: Path | None = None  # where the confidence goes once it is computed
        self._pending_map = None  # the map shown when that export was asked for
        if workbench is not None:  # a re-match uses the pipeline panel's methods and parameters
            self.correction.settings_provider = workbench.panel.settings
        ev = self.correction.events
        ev.started.connect(self._on_started)
        ev.stage.connect(self._on_stage)
        ev.failed.connect(self._on_failed)
        ev.suggestions.connect(self._on_suggestions)
        ev.confidence.connect(self._on_confidence)
        ev.errors.connect(self._on_errors)
        window.landmark_panel.suggestRequested.connect(self.suggest_landmark)
        app.session.events.map.connect(self._update_actions)
        app.session.events.map.connect(self._on_map)
        app.session.events.pair.connect(self._on_pair)
        # after the Correction's own handler (which may start a re-match): the lines describe the result
        app.session.undo_stack.applied.connect(self._on_history)

    def attach_actions(self, actions) -> None:
        """Take the :class:`~.actions.ActionSet` (the toggle's state follows the model)."""
        self.actions = actions
        actions["auto_rematch"].setChecked(self.correction.auto)
        self._update_actions()

    def _update_actions(self) -> None:
        if self.actions is not None:
            m = self.app.session
            self.actions["suggest"].setEnabled(m.p2p is not None)
            self.actions["rematch_now"].setEnabled(m.has_pair)

    # --- suggestions --------------------------------------------------------------------------------
    def suggest_landmark(self) -> int | None:
        """Edit > Suggest landmark: frame and mark the next suggested target vertex; returns it (None: computing)."""
        w = self.window
        if self.app.session.p2p is None:
            w.show_error("There is no map to suggest landmarks for yet: run the pipeline, or load a map.")
            return None
        j = self.correction.suggest()
        if j is None:
            self._waiting_for_suggestion = True
            w.status("Finding where one more landmark would help most…")
            return None
        self._show_suggestion(j)
        return j

    def _on_suggestions(self) -> None:
        if self._waiting_for_suggestion and self.correction.suggestions:
            self._waiting_for_suggestion = False
            self._show_suggestion(self.correction.suggestions[self.correction.suggestion_index])

    def _show_suggestion(self, j: int) -> None:
        from corrkit.suggest import RADIUS

        w, m = self.window, self.app.session
        self.app.interaction.suggest(j)
        k = self.correction.suggestion_index + 1
        conf = self.correction.confidence_of(m.p2p)
        note = f" (confidence there {conf[j]:.2f})" if conf is not None else ""
        # the source view shows where the map sends the suggested point now: the likely match is near it
        s = int(m.p2p[j])
        w.view_pair.frame_regions(j, RADIUS * math.sqrt(m.target.area), s if s >= 0 else None,
                                  RADIUS * math.sqrt(m.source.area))
        # what to do first: a narrow window's status bar cuts the end of the line
        w.status(f"Suggestion {k} of {len(self.correction.suggestions)}: click its match on the source "
                 f"(S: next; Esc: cancel; a click on the target moves it). Target vertex "
                 f"{m.file_index(TARGET, j)}{note}.")

    # --- re-matching -------------------------------------------------------------------------------
    def set_auto(self, on: bool) -> None:
        """Pipeline > Re-match after edits."""
        self.correction.set_auto(on)
        if self.workbench is not None:
            self.workbench.panel.set_stale(False if on else self.app.runs.stale)

    def rematch_now(self) -> None:
        """Pipeline > Re-match now: the whole pipeline for the current landmarks, off the UI thread."""
        self.correction.rematch(trigger=None)

    def _on_started(self, job) -> None:
        n = len(job.key)
        text = f"Re-matching with {n} landmark{'s' if n != 1 else ''}…"
        self.window.status(text)
        if self.workbench is not None:
            self.workbench.panel.status_label.setText(text)

    def _on_stage(self, job, stage: str) -> None:
        self._tell(self.stage_text(job, stage), final=stage == "full")
        self._show_warnings(job)

    def _show_warnings(self, job) -> None:
        """The re-match's warnings (a ShapeWarning: "... matched as complete") in the banner, as a load's are."""
        if not job.warnings or self._warned == (id(job), len(job.warnings)):
            return
        self._warned = (id(job), len(job.warnings))
        for line in job.warnings:
            self.window.dialogs.note("warning", line)
        n = len(job.warnings)
        self.window.banner.show_messages("warning", f"Re-matched, with {n} note{'s' if n > 1 else ''}:", job.warnings)

    @staticmethod
    def stage_text(job, stage: str) -> str:
        """What a re-match stage did, and (once its confidence is known) whether the edit helped the map."""
        seconds = job.seconds.get(stage, float("nan"))
        if stage == "fast":
            return f"Re-matched: the first map (IFM*) {seconds:.1f} s after the edit; the full method continues…"
        text = f"Re-matched with the full method ({job.settings.label or job.settings.refiner})"
        after = job.confidence.get(stage)
        if after is not None:  # without ground truth, the sign the edit helped (early: bars cut the end)
            before = job.confidence_before
            text += f": mean confidence {after:.2f}" + (f" (was {before:.2f})" if before is not None else "")
        error = job.error.get(stage)
        if error is not None:  # with ground truth: the mean over every row, as a Run's final line
            text += f", mean error {error:.4f}"
        return text + f", {seconds:.1f} s after the edit."

    # --- export -----------------------------------------------------------------------------------
    def ask_export_confidence(self) -> None:
        """Export > Confidence: the map's confidence per target vertex, as ``corrkit match --confidence`` writes it."""
        m = self.app.session
        if m.p2p is None:
            self.window.show_error("There is no map yet: run the pipeline, or load a map.")
            return
        start = Path(self.app.loader.start_dir() or ".") / f"{m.source.name}--{m.target.name}_confidence.txt"
        p = self.window.dialogs.save_file("Export confidence", str(start), "Text (*.txt);;All files (*)")
        if p:
            self.export_confidence(p)

    def export_confidence(self, path) -> Path | None:
        """Write the shown map's confidence (target file order, after a ``#`` header) to ``path``; returns it.

        When the confidence is not known yet it is computed off the UI thread and written once it
        arrives (returns None then; the status bar says so).
        """
        from corrkit.errors import CorrkitError
        from corrkit.mapio import confidence_to_file_order, write_confidence

        m = self.app.session
        conf = self.correction.confidence_of(m.p2p)
        if conf is None:
            self._pending_export, self._pending_map = Path(path), m.p2p
            if self.correction.request_confidence() is not None:
                self.window.status(f"Computing the map's confidence; it is written to {path} when ready…")
            return None
        self._pending_export = self._pending_map = None
        try:
            out = write_confidence(path, confidence_to_file_order(conf, m.target), m.target.name)
        except CorrkitError as exc:  # atomicio reports a bad path or a full disk as OutputError
            self.window.show_error(str(exc))
            return None
        self.window.status(f"Wrote {out} (confidence of {m.target.n_file_vertices} target vertices, "
                           f"mean {conf.mean():.3f}).")
        return out

    def _on_pair(self) -> None:
        # a confidence export still waiting belongs to the pair it was asked for: another pair's
        # confidence must not land in that file
        if self._pending_export is not None:
            self.window.status(f"The confidence was not written to {self._pending_export}: another pair was opened.")
        self._pending_export = self._pending_map = None

    def _on_map(self) -> None:
        # a waiting export is of the map shown when it was asked for; a newer map's values must not
        # land in that file under the old map's name
        shown = self.app.session.p2p
        pending = self._pending_map
        if self._pending_export is None or shown is pending:
            return
        if shown is not None and pending is not None and np.array_equal(shown, pending):
            return
        self.window.status(f"The confidence was not written to {self._pending_export}: the map changed before "
                           "its confidence was ready. Export it again for the map shown now.")
        self._pending_export = self._pending_map = None

    def _on_confidence(self) -> None:
        if self._pending_export is not None and self.correction.confidence_of(self.app.session.p2p) is not None:
            self.export_confidence(self._pending_export)
        job = self.correction.job or self.correction.last_job
        if job is not None and job is not self._told and "full" in job.confidence and job.stages[-1:] == ["full"]:
            self._told = job  # once: the confidence event also follows colour-mode requests
            self._tell(self.stage_text(job, "full"), final=True)

    def _on_errors(self, job, p2p, errors) -> None:
        # (the AppModel gave the errors to the colours: they compute none of their own)
        if job.stages:  # (the errors are the last stage's)
            self._tell(self.stage_text(job, job.stages[-1]), final=True)

    def _tell(self, text: str, final: bool = False) -> None:
        # the result stays on the right; once the full method is done the left says what to do next
        self.window.status(NEXT_STEP if final else text)
        self.window.show_result(text)
        if self.workbench is not None:
            self.workbench.panel.status_label.setText(text)

    def _on_history(self, kind: str) -> None:
        # after Ctrl+Z / Ctrl+Shift+Z the status lines must describe the map shown now, not the one taken back
        m = self.app.session
        if kind not in ("undo", "redo") or not m.has_pair:
            return
        c = self.correction
        edit = m.undo_stack.redo_text() if kind == "undo" else m.undo_stack.undo_text()
        line = f"{'Undid' if kind == 'undo' else 'Redid'} “{edit}”"
        if c.running:
            line += ": re-matching…"
        elif m.p2p is not None:
            conf = c.confidence_of(m.p2p)
            these = "these landmarks" if m.landmarks else "no landmarks"
            line += (f": the map shown is the one made for {these}" if c.up_to_date else
                     ": the map shown was made for other landmarks (Ctrl+R: re-match now)")
            line += f", mean confidence {conf.mean():.2f}." if conf is not None else "."
        else:
            line += "."
        self._tell(line, final=False)

    def _on_failed(self, job, message: str) -> None:
        self.window.show_error(f"Re-matching failed: {message}")
