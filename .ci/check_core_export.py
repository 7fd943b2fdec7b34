"""CI check of a core install's export (run with the fresh venv's python): every file is there and sane.

Usage: check_core_export.py EXPORT_DIR MAP_FILE STDERR_FILE SAMPLES_DIR
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

from corrkit.mapio import read_p2p


def main(export: Path, map_file: Path, stderr: Path, samples: Path) -> int:
    prefix = "strip_source--strip_target"
    expected = ["target_to_source.txt", "target_to_source.npy", "source_to_target.txt", "source_to_target.npy",
                "fmap.npy", "fmap.txt", "source.ply", "target.ply", "landmarks.txt", "source.pp", "target.pp",
                "metrics.csv", "session.json"]
    missing = [name for name in expected if not (export / f"{prefix}_{name}").is_file()]
    empty = [name for name in expected if name not in missing and (export / f"{prefix}_{name}").stat().st_size == 0]
    assert not missing and not empty, f"missing: {missing}, empty: {empty}"

    n_target = int((samples / "strip_target.off").read_text().splitlines()[1].split()[0])
    n_source = int((samples / "strip_source.off").read_text().splitlines()[1].split()[0])
    p2p = read_p2p(map_file, n_target=n_target, n_source=n_source)
    exported = read_p2p(export / f"{prefix}_target_to_source.txt", n_target=n_target, n_source=n_source)
    assert np.array_equal(p2p, exported), "--out and the exported map differ"
    gt = read_p2p(samples / "strip_gt.txt", n_target=n_target)
    exact = float(np.mean(p2p == gt))
    assert exact > 0.5, f"only {exact:.1%} exact matches on the sample"
    session = json.loads((export / f"{prefix}_session.json").read_text())
    assert session["map"] and session["source"]["n_file_vertices"] == n_source

    rows = (export / f"{prefix}_metrics.csv").read_text().splitlines()
    assert rows[0].startswith("run,label,step") and len(rows) > 2
    pngs = sorted(p.name for p in export.glob("*.png"))
    notes = [line for line in stderr.read_text().splitlines() if "matplotlib" in line]
    if importlib.util.find_spec("matplotlib") is None:
        assert not pngs and len(notes) == 1, f"without matplotlib: PNGs {pngs}, notes {notes}"
    else:
        assert pngs, "matplotlib is installed but no plot was written"
    print(f"core install export OK: {len(expected)} files, {exact:.1%} exact matches, plots: "
          f"{'skipped (no matplotlib)' if not pngs else len(pngs)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(*map(Path, sys.argv[1:5])))
