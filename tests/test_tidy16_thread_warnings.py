"""corrkit.thread_warnings in the core: each thread's warnings stay its own (tidy16).

Until round 16 the batch tasks recorded with ``warnings.catch_warnings(record=True)``, which is
process-global: on a Dask worker running two tasks on its threads, the block entered second took the
first task's warnings and the first got none. ``CorrespondenceDataset.load`` ignored mesh warnings with
a ``catch_warnings`` filter block, which dropped every other thread's mesh warnings while it lasted.
"""

from __future__ import annotations

import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import pytest

from corrkit.errors import ShapeWarning
from corrkit.thread_warnings import thread_warnings


def _note(text: str, category: type[Warning] = UserWarning) -> None:
    warnings.warn(text, category, stacklevel=1)  # one place for every call: shown once by default


def test_two_threads_recording_at_once_get_exactly_their_own():
    both_in, both_warned = threading.Barrier(2, timeout=10), threading.Barrier(2, timeout=10)

    def task(name: str) -> list[str]:
        with thread_warnings(every_time=True) as mine:
            both_in.wait()
            _note(f"{name}: a note")
            _note("the same note from the same place")
            both_warned.wait()
        return list(mine)

    with ThreadPoolExecutor(2) as pool:
        a, b = pool.map(task, ["a", "b"])
    assert a == ["a: a note", "the same note from the same place"]
    assert b == ["b: a note", "the same note from the same place"]


def test_a_block_of_some_categories_passes_the_others_on():
    with thread_warnings() as outer:
        with thread_warnings(ShapeWarning) as dropped:
            _note("a mesh note", ShapeWarning)
            _note("another note")
        _note("after")
    assert dropped == ["a mesh note"] and outer == ["another note", "after"]


def test_every_time_filter_lasts_while_a_block_is_open():
    from corrkit.thread_warnings import _EVERY_TIME  # (tidy17: installed once, matching while blocks are open)

    with thread_warnings(every_time=True):
        with thread_warnings(every_time=True):
            pass
        assert warnings.filters[0] is _EVERY_TIME and _EVERY_TIME[1].match("any text")
    assert not _EVERY_TIME[1].match("any text")


def _fake_load(both_in: threading.Barrier, both_warned: threading.Barrier):
    def load(path, **_kw):
        both_in.wait()
        _note(f"note on {path}", ShapeWarning)
        both_warned.wait()
        return SimpleNamespace(laplacian=None, mass=None)

    return load


def test_prepare_shape_tasks_on_threads_keep_their_own_mesh_notes(monkeypatch):
    import corrkit.shape
    from corrkit.batch_tasks import prepare_shape

    barriers = threading.Barrier(2, timeout=10), threading.Barrier(2, timeout=10)
    monkeypatch.setattr(corrkit.shape.Shape, "load", staticmethod(_fake_load(*barriers)))
    with ThreadPoolExecutor(2) as pool:
        a, b = pool.map(lambda p: prepare_shape(p, False, 0, False, 1), ["a.off", "b.off"])
    assert a.warnings == ["note on a.off"] and b.warnings == ["note on b.off"]


def test_pair_tasks_on_threads_keep_their_own_notes(monkeypatch):
    """Two pairs at once on a worker's threads: each record holds its own pair's note and no other."""
    import corrkit.batch_tasks as bt
    from corrkit.samples import sample_pair

    paths = sample_pair()
    src = bt.prepare_shape(str(paths["source"]), False, 100, False, 1)
    tgt = bt.prepare_shape(str(paths["target"]), False, 100, False, 1)
    both_in, both_warned = threading.Barrier(2, timeout=30), threading.Barrier(2, timeout=30)

    def ground_truth(job, s, t):
        both_in.wait()
        _note(f"note of the pair {job.source}")
        both_warned.wait()
        return None, None

    monkeypatch.setattr(bt, "_ground_truth", ground_truth)
    jobs = [bt.PairJob(name, "strip_target", "fmap", {}, "zoomout", {"k_max": 40, "k_step": 10}, 1)
            for name in ("first", "second")]
    with ThreadPoolExecutor(2) as pool:
        first, second = pool.map(lambda job: bt.match_pair(src, tgt, job), jobs)
    assert first.warnings == ["note of the pair first"]
    assert second.warnings == ["note of the pair second"]


def test_dataset_load_on_a_thread_leaves_another_threads_mesh_notes(monkeypatch, tmp_path):
    from meshes import grid, write_off

    import corrkit.datasets as ds

    V, F = grid(3, 3)
    write_off(tmp_path / "s_01.off", V, F)
    dataset = ds.CorrespondenceDataset(tmp_path)
    loading, noted = threading.Event(), threading.Event()

    def load(path, **_kw):
        loading.set()
        noted.wait(10)
        _note("the loader's own note", ShapeWarning)
        return SimpleNamespace()

    monkeypatch.setattr(ds.Shape, "load", staticmethod(load))
    with ThreadPoolExecutor(1) as pool, thread_warnings() as mine:  # (its "always" filters come first)
        done = pool.submit(dataset.load, "s_01")
        assert loading.wait(10)
        _note("a note beside the dataset's load", ShapeWarning)
        noted.set()
        done.result(10)
    assert mine == ["a note beside the dataset's load"]


@pytest.fixture(autouse=True)
def _no_filter_left():
    every_time = ("always", None, Warning, None, 0)
    before = every_time in warnings.filters
    yield
    assert (every_time in warnings.filters) == before
