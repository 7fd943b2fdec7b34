"""The correction workflow in the window: Suggest landmark, re-match after edits, what the user is told.

:class:`CorrectionUI` connects the plain-Python :class:`~.correction.Correction` to the window:

- **Suggest landmark** (Edit menu, toolbar, the landmark panel's button; key S): the next target
  vertex where one more landmark pair would help most. The target view turns to look straight at
  it (the source view follows when the cameras are linked, so the likely match is in view too), a
  magenta marker labelled "?" shows it, and the next click on the source completes the pair
  (:meth:`~.interaction.Interaction.suggest`); the new pair then re-matches the map;
- **Re-match after edits** (Pipeline menu, a toggle, on by default) and **Re-match now**;
- the status bar and the pipeline panel say what a re-match is doing; the progress bar and its
  Cancel button follow the re-match task.
"""

from __future__ import annotations

import math

from .interaction import TARGET


class CorrectionUI:
    """Suggestions and re-matching for one :class:`~.main_window.MainWindow`."""

    def __init__(self, window, app, workbench=None):
        self.window = window
        self.app = app
        self.correction = app.correction
        self.workbench = workbench
        self.actions = None
        self._waiting_for_suggestion = False
        if workbench is not None:  # a re-match uses the pipeline panel's methods and parameters
            self.correction.settings_provider = workbench.panel.settings
        ev = self.correction.events
        ev.started.connect(self._on_started)
        ev.stage.connect(self._on_stage)
        ev.failed.connect(self._on_failed)
        ev.suggestions.connect(self._on_suggestions)
        window.landmark_panel.suggestRequested.connect(self.suggest_landmark)
        app.session.events.map.connect(self._update_actions)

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
        w.views[TARGET].frame_region(j, RADIUS * math.sqrt(m.target.area))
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
        seconds = job.seconds.get(stage, float("nan"))
        if stage == "fast":
            text = f"Re-matched: the first map (IFM*) {seconds:.1f} s after the edit; the full method continues…"
        else:
            text = f"Re-matched with the full method ({job.settings.label or job.settings.refiner}), " \
                   f"{seconds:.1f} s after the edit."
        self.window.status(text)
        self.window.show_result(text)
        if self.workbench is not None:
            self.workbench.panel.status_label.setText(text)

    def _on_failed(self, job, message: str) -> None:
        self.window.show_error(f"Re-matching failed: {message}")
