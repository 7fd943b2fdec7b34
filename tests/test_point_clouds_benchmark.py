"""benchmarks/point_clouds.py: a pair that fails is recorded with its error and the run goes on."""

import contextvars
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import point_clouds  # noqa: E402


def run_script(argv: list[str]) -> None:
    """The script's main in a copy of the context: it sets the thread budget for the rest of its context."""
    contextvars.copy_context().run(point_clouds.main, argv)


def test_a_failing_pair_is_recorded_and_the_run_goes_on(tmp_path, monkeypatch, capsys):
    from corrkit.errors import DegenerateMapError

    def run_pair(variant, i, j, shapes, evaluator, refiner, params, init_params=None):
        if (i, j) == (80, 82):
            raise DegenerateMapError("the initial functional map (fmap) is degenerate: rank 1")
        return {"variant": variant, "source": i, "target": j, "refiner": refiner, "mean": float(j), "match_s": 0.5}

    monkeypatch.setattr(point_clouds, "run_pair", run_pair)
    monkeypatch.setattr(point_clouds.ic, "Evaluator", lambda: None)
    monkeypatch.setattr(point_clouds.ic, "test_pairs_80_89", lambda: [(80, 81), (80, 82), (80, 83)])
    out = tmp_path / "clouds.jsonl"
    run_script(["--pairs", "test", "--variants", "mesh", "--out", str(out)])
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [(r["source"], r["target"]) for r in rows] == [(80, 81), (80, 82), (80, 83)]
    failed = rows[1]
    assert "mean" not in failed and failed["variant"] == "mesh" and failed["refiner"] == "ifm"
    assert failed["error"].startswith("DegenerateMapError: the initial functional map (fmap) is degenerate: rank 1")
    assert rows[2]["mean"] == 83.0
    assert "080->082 FAILED: DegenerateMapError" in capsys.readouterr().out
    # A resumed run skips the failed pair too (it is recorded), and runs nothing again.
    run_script(["--pairs", "test", "--variants", "mesh", "--out", str(out)])
    assert len(out.read_text().splitlines()) == 3
