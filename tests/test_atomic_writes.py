"""Atomic writes (``corrkit.atomicio``) within one process: what a failed or finished block leaves."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from corrkit import atomicio

PREVIOUS = "previous result\n"


@pytest.mark.parametrize("writer", ["atomic_write", "atomic_path"])
@pytest.mark.parametrize("failure", ["disk full", "interrupt", "writer error"])
def test_a_failed_block_keeps_the_destination_and_leaves_no_temp(tmp_path, writer, failure):
    # atomic_write and atomic_path share one failure rule: the temporary file goes, the destination
    # stays as it was, and an OS failure comes out as an OutputError naming the path.
    dest = tmp_path / "out.txt"
    dest.write_text(PREVIOUS)
    raised = {"disk full": OSError(errno.ENOSPC, "No space left on device"), "interrupt": KeyboardInterrupt(),
              "writer error": ValueError("the writer failed")}[failure]
    expected = {"disk full": atomicio.OutputError, "interrupt": KeyboardInterrupt, "writer error": ValueError}
    with pytest.raises(expected[failure]) as info:
        with getattr(atomicio, writer)(dest) as target:
            if writer == "atomic_write":
                target.write("partial")
            else:
                Path(target).write_text("partial")
            raise raised
    if failure == "disk full":
        assert "out.txt" in str(info.value)
    assert dest.read_text() == PREVIOUS
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


@pytest.mark.parametrize("writer", ["atomic_write", "atomic_path"])
def test_a_finished_block_replaces_the_destination(tmp_path, writer):
    dest = tmp_path / "out.txt"
    dest.write_text(PREVIOUS)
    with getattr(atomicio, writer)(dest) as target:
        if writer == "atomic_write":
            target.write("new")
        else:
            Path(target).write_text("new")
    assert dest.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_a_path_writer_that_writes_nothing_is_an_error(tmp_path):
    dest = tmp_path / "out.txt"
    dest.write_text(PREVIOUS)
    with pytest.raises(atomicio.OutputError, match="the writer produced no data"):
        with atomicio.atomic_path(dest):
            pass
    assert dest.read_text() == PREVIOUS and sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
