"""Tables of ``benchmarks/conf14.py`` runs: per pair the error, mean confidence, kept (probe) confidence
and escalation of each shape kind, before and after (two record files of the same pairs)::

    python benchmarks/conf14_report.py benchmarks/results/conf14/before.jsonl \\
        benchmarks/results/conf14/after.jsonl --setting auto
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def load(path: Path, setting: str) -> dict:
    out = {}
    for line in path.read_text().splitlines():
        if line:
            r = json.loads(line)
            if r["setting"] == setting:
                out[(r["pair"], r["kind"])] = r
    return out


def cell(r: dict | None) -> str:
    if r is None:
        return "–"
    esc = r.get("escalation")
    mark = (" esc→" + ("changed" if esc["changed"] else "kept")) if esc else ""
    kept = f", kept {r['kept']:.2f}" if r.get("kept") is not None else ""
    return f"{r['error']:.1f} ({r['confidence']:.2f}{kept}{mark}, {r['match_s']:.0f} s)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", type=Path, nargs="+")
    ap.add_argument("--setting", default="auto")
    ap.add_argument("--kinds", default="mesh,mc,cc")
    a = ap.parse_args(argv)
    runs = [load(f, a.setting) for f in a.files]
    kinds = a.kinds.split(",")
    pairs = sorted({p for run in runs for (p, _) in run})
    head = [f"{k} {f.stem}" for k in kinds for f in a.files]
    print("| pair | " + " | ".join(head) + " |")
    print("|---" * (len(head) + 1) + "|")
    for p in pairs:
        print(f"| {p} | " + " | ".join(cell(run.get((p, k))) for k in kinds for run in runs) + " |")
    for k in kinds:
        for f, run in zip(a.files, runs, strict=True):
            rs = [r for (p, kk), r in run.items() if kk == k]
            if not rs:
                continue
            wrong = [r for r in rs if r["error"] > 50]
            esc = [r for r in rs if r.get("escalation")]
            print(f"{k} {f.stem}: {len(rs)} maps, mean error {sum(r['error'] for r in rs) / len(rs):.1f}, "
                  f"wrong (>50) {len(wrong)} with mean confidence "
                  f"{(sum(r['confidence'] for r in wrong) / len(wrong)) if wrong else float('nan'):.3f}, "
                  f"kept below 0.7: {sum(1 for r in wrong if (r.get('kept') or 1) < 0.7)} wrong / "
                  f"{sum(1 for r in rs if r['error'] <= 50 and (r.get('kept') or 1) < 0.7)} right, "
                  f"escalated {len(esc)}, mean time {sum(r['match_s'] for r in rs) / len(rs):.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
