"""``match_collection(stop=...)``: a caller's stop flag ends the batch with the summary of what finished.

The general fix for the lost SIGTERM (a ``KeyboardInterrupt`` raised inside a Dask ``Future.__del__`` is
swallowed by Python): a Python caller with its own signal handling sets a flag, which the batch reads after
every finished pair and while it waits; ``corrkit batch`` uses the same flag.
"""

from __future__ import annotations

import json
import shutil
import threading

import pytest

from corrkit.batch import match_collection
from corrkit.samples import sample_pair

pytest.importorskip("distributed")

FAST = {"k_max": 40, "k_step": 10}


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    """Three shapes (the sample pair and a copy of its source): three pairs."""
    folder = tmp_path_factory.mktemp("stop") / "coll"
    folder.mkdir()
    paths = sample_pair()
    shutil.copy(paths["source"], folder / "a.off")
    shutil.copy(paths["source"], folder / "b.off")
    shutil.copy(paths["target"], folder / "c.off")
    return folder


def _run(collection, out, **kwargs):
    return match_collection(collection, out, "all", refine_params=FAST, scheduler="local", threads_per_worker=1,
                            use_cache=False, progress=False, dashboard=False, **kwargs)


def test_a_flag_set_after_the_first_pair_stops_the_batch_there(collection, tmp_path):
    stop = threading.Event()
    seen = []

    def on_pair(row):
        seen.append(row["status"])
        stop.set()  # as a signal handler or another thread would

    summary = _run(collection, tmp_path, stop=stop, on_pair=on_pair)
    assert seen == ["done"]
    assert summary["interrupted"] is True
    assert summary["counts"]["done"] == 1 and summary["counts"]["remaining"] == 2
    assert json.loads((tmp_path / "summary.json").read_text())["interrupted"] is True
    assert len(list(tmp_path.glob("*__*.txt"))) == 1  # the finished map is kept (a resume skips it: test_batch)


def test_a_flag_set_before_the_batch_runs_no_pair(collection, tmp_path, monkeypatch):
    import corrkit.batch

    def no_scheduler(*args, **kwargs):
        raise AssertionError("no scheduler should start")

    monkeypatch.setattr(corrkit.batch, "open_scheduler", no_scheduler)
    stop = threading.Event()
    stop.set()
    summary = _run(collection, tmp_path, stop=stop)
    assert summary["interrupted"] is True and summary["counts"]["remaining"] == 3


class _SetWhileWaiting:
    """A flag another thread sets while the batch waits for its first pair: set from its third look on
    (the first is before the scheduler starts, the second before the first wait)."""

    def __init__(self) -> None:
        self.looks = 0

    def is_set(self) -> bool:
        self.looks += 1
        return self.looks > 2


def test_a_flag_set_while_the_batch_waits_stops_it_without_a_finished_pair(collection, tmp_path):
    stop = _SetWhileWaiting()
    seen = []
    summary = _run(collection, tmp_path, stop=stop, on_pair=seen.append)
    assert summary["interrupted"] is True and summary["counts"]["done"] == len(seen) < 3
