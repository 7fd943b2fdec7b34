"""The study scripts' JSON-lines records (``benchmarks/ifm_common.py``): what a cut-off run wrote is
what a resumed run skips."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from ifm_common import append_record, emit_record, pending_records, recorded_keys  # noqa: E402


def test_a_resumed_run_sees_the_keys_of_the_records_written(tmp_path, capsys):
    out = tmp_path / "run.jsonl"
    def key(r):
        return (r["pair"][0], r["pair"][1], r["method"])
    assert recorded_keys(out, key) == set() and recorded_keys(None, key) == set()
    emit_record({"pair": [0, 1], "method": "ifm", "error": 0.02}, out)
    emit_record({"pair": [2, 3], "method": "zoomout", "error": 0.03}, out)
    with out.open("a") as fh:
        fh.write("\n")  # a blank line (an editor's, or a cut-off write) is passed over
    emit_record({"pair": [0, 1], "method": "ifm", "error": 0.02}, str(out))
    assert recorded_keys(out, key) == {(0, 1, "ifm"), (2, 3, "zoomout")}
    assert recorded_keys(str(out), lambda r: r["method"]) == {"ifm", "zoomout"}
    assert capsys.readouterr().out.count("\n") == 3  # every record is printed too


def test_pending_records_are_those_of_the_input_not_yet_in_the_output(tmp_path):
    records, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    rows = [{"source": 0, "target": t, "seed": 8, "ratio": 0.7} for t in (1, 2, 3)]
    for r in rows:
        append_record(r, records)
    with records.open("a") as fh:
        fh.write("\n")  # blank lines are passed over
    assert list(pending_records(records, out)) == rows  # no output yet
    append_record({"source": 0, "target": 2, "seed": 8, "score": 1.0}, out)  # a cut-off run wrote one
    assert [r["target"] for r in pending_records(records, out)] == [1, 3]
    assert [r["target"] for r in pending_records(records, out, key=lambda r: (r["source"],))] == []
