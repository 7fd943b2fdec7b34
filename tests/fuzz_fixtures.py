"""Shared settings of the property tests (``tests/test_fuzz_*.py``, hypothesis): how many examples
each property runs, and the count of examples written to ``$CORRKIT_FUZZ_REPORT``. Registered in
``tests/conftest.py`` (``pytest_plugins``).

CI runs 60 examples per property; the recorded campaign (docs/reliability.md) runs
``CORRKIT_FUZZ_EXAMPLES=3000 CORRKIT_FUZZ_REPORT=fuzz.json python -m pytest tests/test_fuzz_*.py``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

FUZZ = settings(max_examples=int(os.environ.get("CORRKIT_FUZZ_EXAMPLES", 60)), deadline=None,
                derandomize=bool(os.environ.get("CI")),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large, HealthCheck.filter_too_much])
EXAMPLES: dict[str, int] = {}  # examples run per property, written to $CORRKIT_FUZZ_REPORT


def count_example(name: str) -> None:
    """Count one example of the property ``name`` for the report."""
    EXAMPLES[name] = EXAMPLES.get(name, 0) + 1


@pytest.fixture(scope="session", autouse=True)
def _fuzz_report():
    """At the end of the run, merge the examples counted into ``$CORRKIT_FUZZ_REPORT`` (when set)."""
    yield
    out = os.environ.get("CORRKIT_FUZZ_REPORT")
    if out:
        old = json.loads(Path(out).read_text()) if Path(out).exists() else {}
        old.update(EXAMPLES)
        Path(out).write_text(json.dumps(old, indent=1, sort_keys=True))
