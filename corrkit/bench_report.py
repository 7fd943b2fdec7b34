"""``corrkit bench`` results: per-method statistics over pairs, text and Markdown tables, plots.

Errors are in units of sqrt(area(source)); the tables print them x10^-3 (:data:`ERROR_SCALE`),
and a pair *fails* when its mean error exceeds :data:`FAIL_THRESHOLD`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import evaluation as ev

FAIL_THRESHOLD = 0.05  # "error > 50" in units of 1e-3 sqrt(area)
ERROR_SCALE = 1e3  # errors are printed x 10^-3


def _median(values: Iterable[float | None]) -> float:
    vals = [float(v) for v in values if v is not None and np.isfinite(v)]
    return float(np.median(vals)) if vals else float("nan")


def summarize(records: Sequence[dict[str, Any]], settings: Sequence[str], labels: Sequence[str]) -> dict[str, Any]:
    """Aggregate per-pair records: per setting and method, the table's statistics and CQC curve."""
    out: dict[str, Any] = {
        "stages": {key: _median(r["stages"][key] for r in records) for key in ("load", "laplacian", "eigenbasis")}
    }
    for setting in settings:
        recs = [r["settings"][setting] for r in records if setting in r["settings"]]
        block: dict[str, Any] = {
            "initial_map": _median(r["initial_map"] for r in recs),
            "descriptors": _median(r["descriptors"] for r in recs),
            "methods": {},
        }
        for label in labels:
            rows = [r["methods"][label] for r in recs if label in r["methods"]]
            if not rows:
                continue
            means = np.array([x["mean"] for x in rows])
            errors = np.concatenate([np.asarray(x["errors"], dtype=np.float64) for x in rows])
            thr, frac = ev.cqc_curve(errors)
            s: dict[str, Any] = {
                "pairs": len(rows),
                "mean": float(means.mean()),
                "median": float(np.median(means)),
                "median_line_error": float(np.median(errors)),
                "failures": int((means > FAIL_THRESHOLD).sum()),
                "auc": float(np.mean([x["auc"] for x in rows])),
                "smoothness": float(np.mean([x["smoothness"] for x in rows])),
                "coverage": float(np.mean([x["coverage"] for x in rows])),
                "coverage_area": float(np.mean([x["coverage_area"] for x in rows])),
                "bijectivity": float(np.mean([x["bijectivity"] for x in rows])),
                "flipped": int(sum(bool(x.get("flipped", False)) for x in rows)),
                "refinement_seconds": _median(x["refinement"] for x in rows),
                "total_seconds": _median(x["total"] for x in rows),
                "cqc": {"thresholds": thr.tolist(), "fractions": frac.tolist()},
            }
            curves = [x.get("curve") for x in rows if x.get("curve")]
            if curves:
                length = max(len(c) for c in curves)
                padded = np.array([[c[min(i, len(c) - 1)]["mean"] for i in range(length)] for c in curves])
                longest = max(curves, key=len)
                s["curve"] = {"step": [st["step"] for st in longest], "k": [st["k"] for st in longest],
                              "mean": padded.mean(axis=0).tolist()}
            block["methods"][label] = s
        out[setting] = block
    return out


def _fmt(x: float | None, spec: str) -> str:
    return "n/a" if x is None or not np.isfinite(x) else format(x, spec)


def format_table(summary: Mapping[str, Any], settings: Sequence[str], labels: Sequence[str]) -> str:
    """The results table (errors x10^-3) and the median seconds per stage, as text."""
    head = (f"{'setting':<10} {'method':<26} {'mean':>7} {'median':>7} {'>50':>4} {'AUC':>6} "
            f"{'smooth':>7} {'cover':>6} {'flip':>4} {'refine s':>9} {'total s':>8}")
    lines = [head, "-" * len(head)]
    for setting in settings:
        block = summary.get(setting)
        if not block:
            continue
        for label in labels:
            s = block["methods"].get(label)
            if s is None:
                continue
            lines.append(
                f"{setting:<10} {label:<26} {s['mean'] * ERROR_SCALE:>7.1f} {s['median'] * ERROR_SCALE:>7.1f} "
                f"{s['failures']:>4d} {s['auc']:>6.3f} {s['smoothness']:>7.2f} {s['coverage']:>6.3f} "
                f"{s['flipped']:>4d} {_fmt(s['refinement_seconds'], '9.2f'):>9} {_fmt(s['total_seconds'], '8.2f'):>8}"
            )
    st = summary["stages"]
    lines.append("")
    lines.append("median seconds per pair: " + ", ".join(f"{k} {_fmt(v, '.2f')}" for k, v in st.items()))
    for setting in settings:
        block = summary.get(setting)
        if block:
            lines.append(f"  {setting}: initial map {_fmt(block['initial_map'], '.2f')} "
                         f"(descriptors {_fmt(block['descriptors'], '.2f')})")
    lines.append("errors x10^-3 of sqrt(area); >50 = pairs with mean error above 0.05; 'mean'/'median' "
                 "over per-pair means; smooth = Dirichlet energy ratio (1 = isometric); "
                 "flip = pairs closer to the mirrored ground truth")
    return "\n".join(lines)


def format_markdown(summary: Mapping[str, Any], settings: Sequence[str], labels: Sequence[str],
                    baseline: str | None = "zoomout") -> str:
    """The summary as a Markdown table (errors x10^-3 of sqrt(area)), with error ratios to ``baseline``."""
    head = ("| setting | method | pairs | mean | median | > 50 | CQC AUC | Dirichlet | coverage | median refine s |"
            + (f" error / {baseline} |" if baseline else ""))
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for setting in settings:
        block = summary.get(setting) or {}
        base = block.get("methods", {}).get(baseline) if baseline else None
        for label in labels:
            s = block.get("methods", {}).get(label)
            if not s:
                continue
            row = (f"| {setting} | {label} | {s['pairs']} | {s['mean'] * ERROR_SCALE:.1f} | "
                   f"{s['median'] * ERROR_SCALE:.1f} | {s['failures']} | {s['auc']:.3f} | {s['smoothness']:.3f} | "
                   f"{s['coverage']:.3f} | {_fmt(s['refinement_seconds'], '.2f')} |")
            if baseline:
                row += f" {s['mean'] / base['mean']:.3f} |" if base else " – |"
            lines.append(row)
    return "\n".join(lines)


def _save(fig, path: Path) -> Path:
    from .atomicio import atomic_path

    fig.tight_layout()
    with atomic_path(path) as tmp:  # a temporary name with the extension, renamed on success
        fig.savefig(tmp, dpi=120, format="png")
    return path


def write_plots(summary: Mapping[str, Any], settings: Sequence[str], labels: Sequence[str],
                directory: str | os.PathLike, prefix: str = "bench") -> list[Path]:
    """CQC curves and mean-error-vs-iteration curves per setting as PNG (matplotlib, no GUI backend)."""
    from matplotlib.figure import Figure

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for setting in settings:
        block = summary.get(setting)
        if not block:
            continue
        fig = Figure(figsize=(5, 4))
        ax = fig.subplots()
        for label in labels:
            s = block["methods"].get(label)
            if s:
                ax.plot(s["cqc"]["thresholds"], s["cqc"]["fractions"], label=f"{label} (AUC {s['auc']:.3f})")
        ax.set_xlabel("geodesic error / sqrt(area)")
        ax.set_ylabel("fraction of points")
        ax.set_title(f"CQC, {setting}")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        written.append(_save(fig, directory / f"{prefix}_cqc_{setting}.png"))
        # Iterative methods only: sampled methods and one-shot ones have (almost) no dense states.
        with_curves = [lab for lab in labels if len(block["methods"].get(lab, {}).get("curve", {}).get("step", [])) > 3]
        if with_curves:
            fig = Figure(figsize=(6, 4))
            ax = fig.subplots()
            for label in with_curves:
                c = block["methods"][label]["curve"]
                ax.plot(c["step"], np.asarray(c["mean"]) * ERROR_SCALE, label=label, marker="." if len(c["step"]) < 30
                        else None)
            ax.set_xlabel("iteration (step of the refiner)")
            ax.set_ylabel("mean geodesic error x1e-3")
            ax.set_title(f"mean error vs iteration, {setting}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
            written.append(_save(fig, directory / f"{prefix}_iterations_{setting}.png"))
    return written
