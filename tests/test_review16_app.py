"""Defects found by review16 in the app code round 16 touched (docs/studies/review16.md); each test
fails without its fix."""

from __future__ import annotations

import shlex

import numpy as np
import pytest
from app_fixtures import open_and_wait

pytestmark = pytest.mark.gui


def test_copy_as_command_names_landmarks_that_corrkit_match_reads_back(qtbot, window, mesh_pair, tmp_path,
                                                                        monkeypatch):
    # A pair file read as 1-based (the app offers it when 0-based is refused) and left unedited was named
    # as it is by "Copy as command" (app/match_command.py), without --landmarks-one-based: corrkit match
    # reads it 0-based, every index one off, and refuses the one equal to the vertex count.
    from corrkit.landmarks import read_landmarks

    monkeypatch.setenv("CORRKIT_AUTOSAVE_DIR", str(tmp_path / "autosave"))
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    n_s, n_t = window.model.source.n_file_vertices, window.model.target.n_file_vertices
    one_based = tmp_path / "matlab_landmarks.txt"
    one_based.write_text(f"1 1\n{n_s} {n_t}\n10 20\n")
    window.loader.load_landmarks([one_based], one_based=True)
    pairs, _ = window.model.landmark_arrays()
    assert pairs.tolist() == [[0, 0], [n_s - 1, n_t - 1], [9, 19]] and not window.model.dirty

    args = shlex.split(window.workbench.command())
    named = args[args.index("--landmarks") + 1]
    one_based_flag = "--landmarks-one-based" in args
    assert np.array_equal(read_landmarks(named, one_based=one_based_flag), pairs)
