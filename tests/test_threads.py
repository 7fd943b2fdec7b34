"""Thread budgets: ``--threads N`` caps every pool, including the eigensolver and large products."""

from __future__ import annotations

import pytest
from threadpoolctl import threadpool_info

from corrkit.threads import available_cores, blas_threads, thread_budget, thread_budget_size, threads_for_product


def _blas_limits() -> set[int]:
    return {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}


def test_budget_caps_large_products_and_whole_budget_blocks():
    with thread_budget(1):
        assert thread_budget_size() == 1
        assert threads_for_product(10_000, 10_000, 100) == 1
        with blas_threads(None):
            assert _blas_limits() == {1}
        with blas_threads(8):  # asking for more than the budget gives the budget
            assert _blas_limits() == {1}
    assert thread_budget_size() == available_cores()
    assert threads_for_product(10_000, 10_000, 100) == available_cores()
    assert threads_for_product(100, 100, 10) == 1


def test_budgets_nest_and_never_exceed_the_outer_one():
    with thread_budget(1):
        with thread_budget(4):
            assert thread_budget_size() == 1
    with thread_budget(None):
        assert thread_budget_size() == available_cores()


def test_run_match_threads_bound_the_eigensolver(monkeypatch, sample_pair):
    """The eigensolver used to run on all cores whatever --threads said."""
    from corrkit import pipeline
    from corrkit.shape import Shape

    seen: list[set[int]] = []
    original = Shape.eigenbasis

    def spy(self, k, *args, **kwargs):
        seen.append(_blas_limits())
        return original(self, k, *args, **kwargs)

    monkeypatch.setattr(Shape, "eigenbasis", spy)
    source, target, landmarks = sample_pair
    pipeline.run_match(source, target, landmarks, refine_params={"k_max": 40}, threads=1)
    assert seen and all(limits == {1} for limits in seen)


@pytest.fixture
def sample_pair():
    """The bundled strip pair with its landmarks (fresh shapes, so nothing is cached in memory)."""
    import numpy as np

    from corrkit.landmarks import read_landmarks
    from corrkit.samples import sample_pair as sample_paths
    from corrkit.shape import Shape

    paths = sample_paths()
    source, target = Shape.load(paths["source"]), Shape.load(paths["target"])
    landmarks = np.asarray(read_landmarks(paths["landmarks"]))
    return source, target, landmarks


def test_set_thread_budget_lasts_for_the_context():
    import contextvars

    def inside():
        from corrkit.threads import set_thread_budget

        set_thread_budget(1)
        return thread_budget_size(), threads_for_product(10_000, 10_000, 100)

    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=available_cores()):  # restores the pools' limits afterwards
        assert contextvars.copy_context().run(inside) == (1, 1)
    assert thread_budget_size() == available_cores()


def test_row_blocks_cover_every_row_once_and_run_inline_within_a_budget_of_one():
    import threading

    import numpy as np

    from corrkit.threads import in_row_blocks

    for budget in (1, 2, 4):
        with thread_budget(budget):
            seen = np.zeros(5000, dtype=int)
            names = set()

            def work(a: int, b: int, seen=seen, names=names) -> None:
                seen[a:b] += 1
                names.add(threading.current_thread().name)
                assert _blas_limits() == {1}  # every block runs single-threaded BLAS
                in_row_blocks(10, lambda x, y: None, 8, min_rows=1)  # nested: inline, no deadlock

            in_row_blocks(5000, work, 8, min_rows=100)
            assert (seen == 1).all()
            if min(budget, available_cores()) == 1:
                assert names == {threading.current_thread().name}
            else:
                assert all(n.startswith("corrkit-rows") for n in names)


def test_in_background_returns_the_result_or_the_error_with_any_budget():
    from corrkit.threads import in_background

    for budget in (1, 2):
        with thread_budget(budget):
            assert in_background(sum, [1, 2, 3]).result() == 6
            failed = in_background(int, "not a number")
            with pytest.raises(ValueError):
                failed.result()
