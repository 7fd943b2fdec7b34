"""The saved maps of ``benchmarks/conf14.py`` re-scored by the confidence of this checkout (after) and by
the signals of the commit before conf14 (before: ``git show 296ba7a:corrkit/confidence_signals.py``,
patched in, same process and caches): Spearman (per pair, pooled) and AUROC (error > 0.05) of ``1 -
confidence`` against the true per-vertex error, per shape kind and setting, and the mean
confidence of each map. Mesh maps must come out bit-identical (checked and printed)::

    python benchmarks/conf14_signals.py --maps benchmarks/results/conf14/maps \\
        --out benchmarks/results/conf14/rescore.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conf14 import KINDS, Shapes  # noqa: E402
from confidence_study import scores  # noqa: E402

BEFORE = "296ba7a"  # the branch point of conf14
PATCHED = ("fold_signal", "stretch_signal", "distortion_signal", "orientation_sign")


def old_signals():
    """The module corrkit.confidence_signals as of :data:`BEFORE`, loaded inside the corrkit package."""
    import subprocess
    import types

    root = Path(__file__).resolve().parent.parent
    src = subprocess.run(["git", "show", f"{BEFORE}:corrkit/confidence_signals.py"], cwd=root, check=True,
                         capture_output=True, text=True).stdout
    module = types.ModuleType("corrkit._confidence_signals_before")
    module.__package__ = "corrkit"
    exec(compile(src, "confidence_signals_before.py", "exec"), module.__dict__)
    return module


def confidence_before(old, *args) -> np.ndarray:
    """:func:`corrkit.confidence.map_confidence` with the signals of :data:`BEFORE` patched in."""
    from corrkit import confidence as cf

    saved = {name: getattr(cf, name) for name in PATCHED}
    try:
        for name in PATCHED:
            setattr(cf, name, getattr(old, name))
        return cf.map_confidence(*args)
    finally:
        for name, f in saved.items():
            setattr(cf, name, f)


def main(argv: list[str] | None = None) -> int:
    from corrkit.confidence import map_confidence
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=Path, required=True)
    ap.add_argument("--pattern", default="*.npz")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    set_thread_budget(1)
    shapes = Shapes()
    old = old_signals()
    groups: dict[tuple[str, str], dict[str, list]] = {}
    per_map = []
    for path in sorted(a.maps.glob(a.pattern)):
        pair, kind, setting = path.stem.split("_")
        i, j = (int(x) for x in pair.split("-"))
        with np.load(path) as d:
            rec = {k: d[k] for k in d.files}
        S, T = shapes.get(i, KINDS[kind][0]), shapes.get(j, KINDS[kind][1])
        lm = rec["landmarks"] if len(rec["landmarks"]) else None
        before = confidence_before(old, S, T, rec["p2p"], rec["C"], lm)
        after = map_confidence(S, T, rec["p2p"], rec["C"], lm)
        verts, err = rec["verts"], rec["err"]
        g = groups.setdefault((kind, setting), {"before": [], "after": []})
        g["before"].append((1.0 - before[verts], err))
        g["after"].append((1.0 - after[verts], err))
        row = {"pair": pair, "kind": kind, "setting": setting, "error": round(1000 * float(err.mean()), 1),
               "before": round(float(before.mean()), 4), "after": round(float(after.mean()), 4),
               "identical": bool(np.array_equal(before, after)),
               "saved_diff": float(np.abs(before - rec["conf"]).max())}
        per_map.append(row)
        print(json.dumps(row), flush=True)
    summary = {}
    for (kind, setting), g in sorted(groups.items()):
        for when in ("before", "after"):
            sc = scores(g[when])
            summary[f"{kind} {setting} {when}"] = {k: round(v, 4) if isinstance(v, float) else v for k, v in sc.items()}
            print(f"{kind:4s} {setting:4s} {when:6s} spearman pair {sc['spearman_pair']:.3f} pooled "
                  f"{sc['spearman_pooled']:.3f} auroc {sc['auroc']:.3f} ({sc['pairs']} maps)", flush=True)
    a.out.write_text(json.dumps({"maps": per_map, "summary": summary}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
