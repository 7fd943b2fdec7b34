"""The output folder of a batch run: maps, per-pair records (resume) and the summary.

Layout of ``DIR``:

- ``SOURCE__TARGET.txt``: the pair's map, written by :func:`corrkit.mapio.write_p2p` (``corrkit match``'s
  format), atomically.
- ``records/SOURCE__TARGET.json``: written atomically *after* the map; it holds the key of the settings
  that made the map, the map's SHA-256 and the pair's summary row. A pair counts as finished when its
  record parses, its key matches this run's and the map file's hash matches the record.
- ``SOURCE__TARGET/``: the pair's other products with ``--export``.
- ``summary.json`` and ``summary.csv``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import numbers
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .atomicio import atomic_path, clean_stale_temps, write_text
from .batch_plan import BatchError
from .session import file_sha256

if TYPE_CHECKING:
    from .batch_tasks import PairOutcome

RECORD_FORMAT = "corrkit-batch-record"
RECORD_VERSION = 1
SUMMARY_FORMAT = "corrkit-batch-summary"
SUMMARY_VERSION = 1
RECORDS = "records"

#: Columns of ``summary.csv``, one row per pair (metrics and timings in seconds; blank when absent).
CSV_FIELDS = (
    "source", "target", "status", "map", "worker", "n_source", "n_target",
    "mean_error", "median_error", "exact_matches", "coverage", "bijectivity", "smoothness", "unmatched",
    "initial_map_s", "descriptors_s", "refinement_s", "evaluation_s", "export_s", "pair_s",
    "load_s", "laplacian_s", "eigenbasis_s", "geodesics_s", "warnings", "message",
)
_METRICS = ("mean_error", "median_error", "exact_matches", "coverage", "bijectivity", "smoothness", "unmatched")
_STAGES = ("initial_map", "descriptors", "refinement", "evaluation", "export", "pair", "load", "laplacian",
           "eigenbasis", "geodesics")


def write_atomic(path: str | os.PathLike, write: Callable[[Path], Any]) -> Path:
    """Write ``path`` through ``write(tmp)`` with :func:`corrkit.atomicio.atomic_path` (same folder, fsync, rename).

    The previous file stays intact until the rename; the temporary file is removed on any failure
    (including KeyboardInterrupt).
    """
    with atomic_path(path) as tmp:
        write(tmp)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """:func:`write_atomic` of a UTF-8 text."""
    return write_text(path, text)


def remove_stale_temps(out: Path) -> int:
    """Remove temporary files and folders that a killed run left in ``out`` (and its records); returns the count."""
    count = 0
    for folder in (out, out / RECORDS):
        if not folder.is_dir():
            continue
        count += len(clean_stale_temps(folder))  # files of corrkit.atomicio left by dead processes
        for p in folder.glob(".*.tmp"):  # export folders being assembled (see batch_tasks)
            try:
                shutil.rmtree(p) if p.is_dir() else p.unlink()
                count += 1
            except OSError:
                pass
    return count


def prepare_out_dir(out: str | os.PathLike) -> Path:
    """Create ``out`` (and its records folder) and check that it is writable, before any work starts."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BatchError("the output folder is a file", path=out, fix="Give a folder for --out.")
    try:
        (out / RECORDS).mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-probe.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise BatchError(f"cannot write into the output folder ({exc.strerror or exc})", path=out,
                         fix="Choose a folder you can write to, with free space.") from None
    remove_stale_temps(out)
    return out


def check_not_inputs(outputs: Iterable[Path], inputs: Iterable[Path]) -> None:
    """Refuse to run when an output path is one of the inputs (real paths: symlinks and ``./`` count)."""
    real_inputs = {os.path.realpath(p): p for p in inputs}
    for out in outputs:
        hit = real_inputs.get(os.path.realpath(out))
        if hit is not None:
            raise BatchError(f"the batch would overwrite its input {hit}", path=out,
                             fix="Write the outputs into another folder (--out).")


def settings_key(settings: Mapping[str, Any]) -> str:
    """A stable hash of everything that determines a pair's map."""
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()


def record_path(out: Path, stem: str) -> Path:
    """The record file of a pair."""
    return out / RECORDS / f"{stem}.json"


def finished_row(out: Path, stem: str, key: str) -> dict[str, Any] | None:
    """The stored summary row of a finished pair, or None if it must be (re)computed.

    Finished means: the record parses, was made with the same settings key, and the map file exists with
    the SHA-256 the record states (a truncated, edited or missing map is recomputed).
    """
    try:
        record = json.loads(record_path(out, stem).read_text(encoding="utf-8"))
        if (not isinstance(record, dict) or record.get("format") != RECORD_FORMAT
                or record.get("version") != RECORD_VERSION or record.get("key") != key
                or not isinstance(record.get("row"), dict)):
            return None
        if file_sha256(out / f"{stem}.txt") != record.get("map_sha256"):
            return None
    except (OSError, ValueError, RecursionError):
        return None
    return record["row"]


def write_pair(out: Path, stem: str, key: str, outcome: PairOutcome, one_based: bool, row: Mapping[str, Any]) -> None:
    """Write a pair's map (``corrkit match``'s format), then its record, each atomically."""
    from .mapio import write_p2p

    map_path = out / f"{stem}.txt"
    write_atomic(map_path, lambda tmp: write_p2p(tmp, outcome.p2p_file, one_based=one_based,
                                                  source_name=outcome.source_name, target_name=outcome.target_name))
    record = {"format": RECORD_FORMAT, "version": RECORD_VERSION, "key": key,
              "map_sha256": file_sha256(map_path), "row": dict(row)}
    write_text_atomic(record_path(out, stem), json.dumps(_jsonable(record), indent=1) + "\n")


def _jsonable(value: Any) -> Any:
    """JSON-safe values: NaN/inf as null, numpy scalars as Python numbers."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def csv_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """A summary row flattened to :data:`CSV_FIELDS`."""
    flat: dict[str, Any] = {k: row.get(k, "") for k in ("source", "target", "status", "map", "worker",
                                                         "n_source", "n_target", "message")}
    metrics = row.get("metrics") or {}
    timings = row.get("timings") or {}
    for m in _METRICS:
        v = metrics.get(m)
        # a count (unmatched) exactly: '.6g' wrote 1,234,567 as 1.23457e+06
        flat[m] = "" if v is None else str(int(v)) if isinstance(v, numbers.Integral) else f"{v:.6g}"
    for s in _STAGES:
        v = timings.get(s)
        flat[f"{s}_s"] = "" if v is None else f"{v:.4f}"
    flat["warnings"] = " | ".join(row.get("warnings") or [])
    flat["message"] = flat["message"] or ""
    return flat


def write_summary(out: Path, summary: Mapping[str, Any]) -> None:
    """``summary.json`` (everything) and ``summary.csv`` (one row per pair), atomically."""
    write_text_atomic(out / "summary.json", json.dumps(_jsonable(summary), indent=1) + "\n")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in summary["pairs"]:
        writer.writerow(csv_row(row))
    write_text_atomic(out / "summary.csv", buf.getvalue())
