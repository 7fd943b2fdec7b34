"""The look-ahead study's reports (benchmarks/suggest_lookahead.py) on synthetic records."""

from __future__ import annotations

import importlib.util
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "suggest_lookahead.py"


@pytest.fixture(scope="module")
def mod():
    spec = importlib.util.spec_from_file_location("suggest_lookahead", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cand(error: float, j: int) -> dict:
    return {"j": j, "src": j, "tgt": j, "error": error, "fps": True, "conf": 0.5, "mass": 0.1 * j,
            "dist": float("nan"), "err_here": 0.01 * j, "suggest_rank": None}


def _records(errors_la, errors_sug, errors_fps, random_curves, cands, name="001-002", kind="intra"):
    base = {"pair": name, "kind": kind, "seconds": 0.0, "candidates_n": len(cands), "top": 0}
    recs = [{**base, "placement": "lookahead", "seed": None, "errors": errors_la, "picks": [0],
             "candidates": [[_cand(e, j) for j, e in enumerate(cands)]], "rematches": len(cands)},
            {**base, "placement": "suggested", "seed": None, "errors": errors_sug, "picks": [[0, 0, 0]]},
            {**base, "placement": "fps", "seed": None, "errors": errors_fps, "picks": [[0, 0, 0]]}]
    recs += [{**base, "placement": "random", "seed": s, "errors": c, "picks": [[0, 0, 0]]}
             for s, c in enumerate(random_curves)]
    return recs


def test_best_of_k_matches_enumeration(mod):
    """The expected minimum of k candidates drawn without replacement equals brute-force enumeration."""
    rng = np.random.default_rng(3)
    cands = rng.uniform(0.01, 0.03, 7).tolist()
    recs = _records([0.02, min(cands)], [0.02, 0.02], [0.02, 0.02], [[0.02, 0.02]], cands)
    text = mod.best_of_k([r for r in recs if r["placement"] == "lookahead"], ks=(1, 3, 7))
    cells = [float(c) for c in text.splitlines()[-1].strip("|").split("|")[2:]]
    for k, got in zip((1, 3, 7), cells, strict=True):
        want = np.mean([min(c) for c in itertools.combinations(cands, k)])
        assert got == pytest.approx(1000 * want, abs=0.006)  # two decimals in the table
    assert cells[0] > cells[1] > cells[2]


def test_report_gain_against_mean_of_seeds(mod, tmp_path):
    """The look-ahead gain is against the mean over random seeds, per click, and the per-pair line agrees."""
    recs = _records([0.020, 0.015], [0.020, 0.018], [0.020, 0.019], [[0.020, 0.019], [0.020, 0.021]],
                    [0.015, 0.02, 0.025])
    path = tmp_path / "r.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in recs) + "\n")
    text = mod.report(path)
    # random mean 20.0 at click 1: look-ahead 15.0 is 25 % below, suggested 18.0 is 10 % below
    assert "1 clicks 25 %" in text
    assert "suggested below random: 1: 10 %" in text
    assert "| 001-002 | intra | 20.0 | 15.0 | 18.0 | 19.0 | 20.0 (19.0-21.0) | 25 % | 10 % |" in text


def test_report_skips_pairs_without_lookahead(mod, tmp_path):
    """A pair cut off before its look-ahead record is left out of every table (no mixed pair sets)."""
    full = _records([0.02, 0.015], [0.02, 0.018], [0.02, 0.019], [[0.02, 0.02]], [0.015, 0.02])
    partial = [r for r in _records([0.05, 0.01], [0.05, 0.05], [0.05, 0.05], [[0.05, 0.05]], [0.01],
                                   name="003-004") if r["placement"] != "lookahead"]
    path = tmp_path / "r.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in full + partial) + "\n")
    text = mod.report(path)
    assert "003-004" not in text
    assert "(1 pairs with the look-ahead)" in text
