"""The Export menu's files written on a worker thread: Export > Everything takes seconds (the metric
plots, the PLY meshes; 2.5-3.3 s at 5k vertices), which froze the window when it ran on the UI thread.

The bundle (map, landmarks, settings, metrics) is taken on the UI thread when the menu entry is
chosen, so a later edit does not change what is written; a failure (a full disk) is the task's error
dialog, and nothing is reported as written.
"""

from __future__ import annotations

from pathlib import Path

from corrkit.thread_warnings import thread_warnings


def write_exports(bundle, folder, names: list[str] | None, params: dict) -> tuple[list[Path], list[str]]:
    """Run the exporters (all with data, or ``names``) into ``folder``: ``(files written, the texts of
    the warnings they raised on this thread)``, e.g. a session written without a ground-truth file
    that is gone."""
    from corrkit.export import run_exporters

    with thread_warnings() as notes:
        files = run_exporters(bundle, folder, names, params=params)
    return list(files), list(notes)


def start_export(workbench, folder, names: list[str] | None = None) -> int:
    """Write the exporters' files (all with data, or ``names``) into ``folder`` on a worker; returns the task id.

    Refused while another export is being written. When the files are written, Export > Everything adds
    the confidence the colours show and the status bar says how many files went where (:func:`finish_export`).
    """
    from corrkit.errors import CorrkitError

    tasks = workbench.window.app.tasks
    running = getattr(workbench, "running_export", None)
    if running is not None and tasks.is_running(running[0]):  # two bundles' files would mix in one folder
        raise CorrkitError(f"an export to {running[1]} is still being written",
                           fix="Wait until the status bar says it is done, then export again.")
    bundle = workbench.bundle()  # raises (no map) before anything starts
    params = workbench.export_params()
    folder = Path(folder)

    def work(ctx):
        ctx.report(f"Exporting to {folder.name}…", -1.0)
        return write_exports(bundle, folder, names, params)

    task_id = tasks.start(work, "export")
    workbench.running_export = (task_id, folder)

    ev = tasks.events

    def finished(tid: int, result) -> None:
        if tid == task_id:
            ended(tid)
            files, notes = result
            finish_export(workbench, folder, list(files), bundle if names is None else None, notes)

    def ended(tid: int, *_args) -> None:  # the failure's dialog is the window's (every task's)
        if tid == task_id:
            ev.finished.disconnect(finished)
            ev.failed.disconnect(ended)
            ev.cancelled.disconnect(ended)

    ev.finished.connect(finished)
    ev.failed.connect(ended)
    ev.cancelled.connect(ended)
    workbench.window.status(f"Exporting to {folder}…")
    return task_id


def finish_export(workbench, folder, files: list[Path], everything=None, notes: list[str] = ()) -> list[Path]:
    """Show the exporters' warnings ``notes`` and say what was written; Export > Everything (``everything``:
    the bundle it wrote) adds the confidence the colours show, unless the map or pair shown is no longer
    the bundle's (changed while it wrote)."""
    for line in notes:
        workbench.window.show_warning(line)
    cui, m, note = getattr(workbench.window, "correction_ui", None), workbench.model, ""
    if cui is not None and everything is not None:
        if m.p2p is everything.p2p and m.target is everything.target:
            conf = cui.export_confidence(Path(folder) / f"{everything.prefix}_confidence.txt")
            files = [*files, conf] if conf is not None else list(files)
        else:  # the colours' confidence is another map's: it must not join these files
            note = (" Its confidence was not written: the map changed while the files were written"
                    " (Export > Confidence writes the map shown now's).")
    workbench.window.status(f"Exported {len(files)} files to {folder}.{note}")
    return files
