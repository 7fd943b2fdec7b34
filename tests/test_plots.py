"""The library's PNG writers leave the caller's matplotlib backend alone and write real PNG files."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("matplotlib")

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_metric_and_bench_plots_keep_the_callers_backend(tmp_path):
    """A program that chose its backend (here 'svg') still has it after corrkit drew its PNGs."""
    code = textwrap.dedent(f"""
        import json, sys
        import matplotlib
        matplotlib.use("svg")
        from corrkit import bench, export

        rows = [dict(run=1, label="ifm", step=s, k=30 + 5 * s, seconds=0.1 * s, energy=1.0 / (s + 1),
                     coverage=0.5 + 0.05 * s, smoothness=2.0 - 0.1 * s, mean_error=0.02 - 0.001 * s)
                for s in range(5)]
        a = export.write_metric_plots({str(tmp_path / "metrics")!r}, rows, "pair")
        summary = {{"landmarks": {{"methods": {{"ifm": {{
            "cqc": {{"thresholds": [0.0, 0.05, 0.1], "fractions": [0.0, 0.8, 1.0]}}, "auc": 0.9,
            "curve": {{"step": [0, 1, 2, 3, 4], "mean": [0.03, 0.02, 0.018, 0.017, 0.016]}}}}}}}}}}
        b = bench.write_plots(summary, ["landmarks"], ["ifm"], {str(tmp_path / "bench")!r})
        print(json.dumps({{"backend": matplotlib.get_backend(), "files": [str(p) for p in a + b],
                          "pyplot": "matplotlib.pyplot" in sys.modules}}))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["backend"].lower() == "svg"
    assert not out["pyplot"]  # no global figure manager either
    names = sorted(p.rsplit("/", 1)[-1] for p in out["files"])
    assert names == ["bench_cqc_landmarks.png", "bench_iterations_landmarks.png", "pair_coverage.png",
                     "pair_energy.png", "pair_mean_error.png", "pair_smoothness.png"]
    for path in out["files"]:
        with open(path, "rb") as fh:
            assert fh.read(8) == PNG_MAGIC
