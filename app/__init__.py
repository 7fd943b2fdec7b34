"""corrkit_app: the PySide6 + Open3D desktop program (``corrkit-app``, also ``corrkit gui``).

Layout
------
- :mod:`.main`: command line (parsed before any heavy import; ``--screenshot`` runs headless).
- :mod:`.main_window`: the window, a view of a :class:`.model.SessionModel` (shapes, map, ground
  truth, landmarks with a ``QUndoStack``). Later panels add docks with ``MainWindow.add_dock`` and
  set maps with ``window.model.set_map(p2p, label)``.
- :mod:`.view`: one 3D view (own :class:`.camera.OrbitCamera`, coalesced redraws, picking);
  :mod:`.renderer`: offscreen Open3D Visualizers from a process-wide pool (never destroyed, see
  ``../shared/notes/open3d-in-qt.md``); :mod:`.picking`: ray casting and inverse maps.
- :mod:`.tasks`: loading, eigenbases and error maps on worker threads, with cancel.
- :mod:`.autosave`: landmarks and view state per pair, in ``$CORRKIT_AUTOSAVE_DIR`` or
  ``$XDG_STATE_HOME/corrkit/autosave`` (default ``~/.local/state/corrkit/autosave``).

Mouse: left drag orbits, right/middle (or Shift+left) drag pans, wheel zooms, click picks. Keys: L
landmark mode, K link cameras, W wireframe, H shading, R reset views, Esc cancels a pending pick.

Importing this package imports nothing heavy; Qt and Open3D load when a window is made.
"""
