"""A SIGTERM whose KeyboardInterrupt Python swallows (raised inside a ``__del__``, as when the Dask
client releases a future during garbage collection) still stops ``corrkit batch``: seen in CI under
load, the batch ran on to the end and exited 0."""

from __future__ import annotations

import argparse
import os
import signal

import pytest

import corrkit.batch
from corrkit import batch_cli


class _ReleasedFuture:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here; its KeyboardInterrupt is swallowed


def _args(tmp_path) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    batch_cli.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["batch", str(tmp_path), "--all-pairs", "--out", str(tmp_path / "out"), "--quiet"])


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the swallowed interrupt, on purpose
def test_a_signal_lost_in_a_del_stops_the_batch_at_the_next_finished_pair(tmp_path, monkeypatch):
    finished = []

    def fake_match_collection(*args, stop=None, **kwargs):
        for i in range(3):
            if stop.is_set():  # (as the batch reads its stop flag after every finished pair)
                break
            if i == 0:
                _ReleasedFuture()  # freed at once: the signal arrives inside __del__
            finished.append(i)
        return {"counts": {"pairs": 3, "done": len(finished), "skipped": 0, "failed": 0}, "pairs": [],
                "failures": [], "interrupted": stop.is_set()}

    monkeypatch.setattr(corrkit.batch, "match_collection", fake_match_collection)
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        batch_cli.run(_args(tmp_path))
    assert finished == [0]  # stopped after the pair that finished when the signal came
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_without_a_signal_the_batch_runs_to_the_end(tmp_path, monkeypatch, capsys):
    def fake_match_collection(*args, stop=None, **kwargs):
        assert not stop.is_set()
        return {"counts": {"pairs": 3, "done": 3, "skipped": 0, "failed": 0}, "pairs": [], "failures": []}

    monkeypatch.setattr(corrkit.batch, "match_collection", fake_match_collection)
    assert batch_cli.run(_args(tmp_path)) == 0
    assert "3 done" in capsys.readouterr().out
