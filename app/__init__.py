"""corrkit_app: the PySide6 + Open3D desktop program (``corrkit-app``, also ``corrkit gui``).

Layout
------
The model is plain Python (no Qt; its tests need no QApplication), in the style of napari's
``ViewerModel``:

- :mod:`.app_model`: :class:`~.app_model.AppModel` composes the pieces below for one window;
- :mod:`.model`: the session (shapes, map, ground truth, landmarks), with psygnal ``events`` and
  the undo history of :mod:`.commands` (a map can join a landmark edit, so undo restores both);
- :mod:`.interaction`: what a click does (explore, add a pair, move a landmark), a state machine;
- :mod:`.coloring`: colour modes, error values and the legend's words;
- :mod:`.loading`: pairs and their files off the UI thread; :mod:`.files`: file formats;
- :mod:`.run_controller`: the matching pipeline step by step on a worker;
- :mod:`.tasks`, :mod:`.dispatch`: worker threads, and results handed back to the owning thread;
- :mod:`.session_state`, :mod:`.autosave`: what the autosave keeps, and the file itself;
- :mod:`.geodesic`, :mod:`.colors`, :mod:`.camera`, :mod:`.picking`, :mod:`.spectral_worker`: numerics.

The Qt side:

- :mod:`.build`: ``build_app()`` puts model, window, workbench and menus together;
- :mod:`.qt_bridge`: the thin adapter (GUI-thread dispatcher, Undo/Redo actions);
- :mod:`.main_window`, :mod:`.file_commands`, :mod:`.dialogs`, :mod:`.window_autosave`: the window;
- :mod:`.actions`: every menu entry, toolbar button and shortcut in one table;
- :mod:`.workbench`, :mod:`.pipeline_panel`, :mod:`.param_form`, :mod:`.plot_panel`: pipeline,
  generated parameter forms and the live plot;
- :mod:`.view`, :mod:`.renderer`, :mod:`.legend`, :mod:`.landmark_panel`: widgets; the views render
  offscreen with Open3D Visualizers from a process-wide pool (never destroyed, see
  ``../shared/notes/open3d-in-qt.md``);
- :mod:`.main`: the command line (parsed before any heavy import; ``--screenshot`` runs headless).

Autosave: landmarks and view state per pair, in ``$CORRKIT_AUTOSAVE_DIR`` or
``$XDG_STATE_HOME/corrkit/autosave`` (default ``~/.local/state/corrkit/autosave``).

Mouse: left drag orbits, right/middle (or Shift+left) drag pans, wheel zooms, click picks. Keys: L
landmark mode, K link cameras, W wireframe, H shading, R reset views, Esc cancels a pending pick.

Importing this package imports nothing heavy; Qt and Open3D load when a window is made.
"""
