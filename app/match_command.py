"""*Copy as command* (Export menu): the ``corrkit match`` line that reproduces the window's pair,
landmarks, plugin settings, ground truth and cleaning in a shell."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

from corrkit.cloud_normals import DEFAULT_CLOUD_NORMALS
from corrkit.errors import CorrkitError

from .run_settings import RunSettings


def _fmt(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def match_command(m, s: RunSettings, gt_paths, one_based: bool) -> str:
    """The ``corrkit match …`` line that reproduces settings ``s`` on the pair of session model ``m``
    (non-default parameter values only; ``gt_paths`` the ground-truth files loaded, if any)."""
    from corrkit.registry import registry

    if not m.has_pair or m.source.path is None or m.target.path is None:
        raise CorrkitError("no shapes are loaded from files", fix="Open a pair first (File > Open pair).")
    reg = registry()
    ispec, rspec = reg.get("initialiser", s.initialiser), reg.get("refiner", s.refiner)
    args = ["corrkit", "match", str(Path(m.source.path).resolve()), str(Path(m.target.path).resolve())]
    lm = landmark_file_for_command(m)
    if lm is not None:
        args += ["--landmarks", str(lm)]
    args += ["--init", s.initialiser]
    for p in ispec.params:
        if s.init_params.get(p.name) != p.default:
            args += ["--set", f"init.{p.name}={_fmt(s.init_params[p.name])}"]
    args += ["--refine", s.refiner]
    for p in rspec.params:
        if s.refine_params.get(p.name) != p.default:
            args += ["--set", f"{p.name}={_fmt(s.refine_params[p.name])}"]
    if s.cloud_normals != DEFAULT_CLOUD_NORMALS:
        args += ["--cloud-normals", s.cloud_normals]
    if gt_paths:  # a map file, or the source's and the target's .vts files
        args += ["--gt", *(str(Path(p).resolve()) for p in gt_paths)]
    cleaning = getattr(m.source, "cleaning", {})
    if cleaning.get("keep_largest_component"):
        args += ["--keep-largest"]
    if cleaning.get("min_component") is not None:
        args += ["--min-component", _fmt(cleaning["min_component"])]
    prefix = f"{m.source.name}--{m.target.name}"
    args += ["--out", f"{prefix}_map.txt"]
    if one_based:
        args += ["--one-based"]
    return shlex.join(args)


def landmark_file_for_command(m) -> Path | None:
    """The landmark file the command names: the one loaded when it is unedited and reads back (0-based,
    as ``corrkit match`` reads it) as these landmarks, else a copy written into the autosave folder (None
    without landmarks). A file the app read as 1-based is copied: named as it is, every index was one off."""
    if not m.landmarks:
        return None
    pairs, names = m.landmark_arrays()
    p = m.landmark_path
    if p is not None and not m.dirty and p.suffix.lower() == ".txt" and p.exists() and _reads_as(p, pairs):
        return p.resolve()
    from . import autosave
    from .files import write_landmark_file

    folder = autosave.autosave_dir() / "commands"
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{m.source.name}--{m.target.name}_landmarks.txt"
    write_landmark_file(out, pairs, names)
    return out.resolve()


def _reads_as(path: Path, pairs) -> bool:
    """True if the pair file ``path`` read 0-based holds exactly ``pairs``."""
    import numpy as np

    from corrkit.landmarks import read_landmarks

    try:
        return bool(np.array_equal(read_landmarks(path), pairs))
    except CorrkitError:
        return False
