"""Round-13 review (docs/studies/review13.md): core defects found by running the round-12/13 changes."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from meshes import icosphere

from corrkit.errors import MapError
from corrkit.shape import Shape


@pytest.fixture(scope="module")
def sphere_pair():
    V, F = icosphere(2)
    return Shape(V, F, "a"), Shape(V * 1.01, F, "b")


def _gt_args(*paths) -> argparse.Namespace:
    return argparse.Namespace(gt=[str(p) for p in paths], gt_one_based=False)


def test_two_vts_ground_truth_names_the_line_that_does_not_fit(tmp_path, sphere_pair):
    """``--gt SRC.vts TGT.vts`` with a -1 line said 'names target vertex 161 (0-based) but the target
    mesh has 162 vertices' (it quoted the largest index, which fits, not the one that does not)."""
    from corrkit.cli_match import _read_ground_truth

    M, N = sphere_pair
    n = M.n_vertices
    src = tmp_path / "a.vts"
    src.write_text("\n".join(str(i + 1) for i in range(n)) + "\n")
    holed = tmp_path / "b.vts"
    holed.write_text("\n".join(["5", "-1"] + [str(i + 1) for i in range(2, n)]) + "\n")
    with pytest.raises(MapError) as e:
        _read_ground_truth(_gt_args(src, holed), M, N)
    text = str(e.value)
    assert "line 2" in text and "-1" in text and f"vertex {n - 1}" not in text
    beyond = tmp_path / "c.vts"
    beyond.write_text("\n".join([str(n + 7)] + [str(i + 1) for i in range(1, n)]) + "\n")
    with pytest.raises(MapError) as e:
        _read_ground_truth(_gt_args(src, beyond), M, N)
    assert "line 1" in str(e.value) and f"vertex {n + 6} (0-based)" in str(e.value)
    good = _read_ground_truth(_gt_args(src, src), M, N)
    np.testing.assert_array_equal(good[0], np.arange(n))


def test_the_apps_two_vts_ground_truth_says_which_line_holds_minus_one(tmp_path, sphere_pair):
    """The app refused a -1 line of a .vts pair as 'ground-truth source index -1 is out of range: the
    file has 162 vertices', which names no line and suggests the wrong mesh."""
    from corrkit_app.files import read_ground_truth

    M, N = sphere_pair
    n = M.n_vertices
    src = tmp_path / "a.vts"
    src.write_text("\n".join(["-1"] + [str(i + 1) for i in range(1, n)]) + "\n")
    tgt = tmp_path / "b.vts"
    tgt.write_text("\n".join(str(i + 1) for i in range(n)) + "\n")
    with pytest.raises(MapError) as e:
        read_ground_truth([src, tgt], M, N)
    assert "line 1 holds -1" in str(e.value) and "out of range" not in str(e.value)
    assert read_ground_truth([tgt, tgt], M, N).n_rows == n


def test_the_escalation_parameters_help_names_only_the_sources_it_probes():
    """The ``escalate_below`` help said it also probes 'the next candidates', a study source that is not
    among :data:`corrkit.escalation.ESCALATE_SOURCES` (round 12 left it out)."""
    from corrkit.escalation import ESCALATE_SOURCES
    from corrkit.registry import registry

    spec = registry().get("initialiser", "fmap")
    text = next(p for p in spec.params if p.name == "escalate_below").help
    assert ("next candidates" in text) == ("next" in ESCALATE_SOURCES)
    assert "reverse direction" in text and "other descriptor" in text
