"""review16: defects found reviewing round 16's product changes (docs/studies/review16.md)."""

from __future__ import annotations

import warnings

import pytest

from corrkit.errors import ShapeWarning
from corrkit.thread_warnings import thread_warnings


def _mesh_note() -> None:
    warnings.warn("a mesh note", ShapeWarning, stacklevel=1)


@pytest.mark.parametrize("action", ["ignore", "error"])
def test_a_users_filter_for_a_corrkit_category_outlives_a_block(action):
    # corrkit.thread_warnings put 'always' for ShapeWarning (and corrkit's other note categories) first
    # in the process-wide filters on its first use: since round 16 a library call
    # (CorrespondenceDataset.load, a batch task) did it, and a script's own
    # filterwarnings('ignore' or 'error', category=ShapeWarning) was overridden from then on.
    with warnings.catch_warnings():
        warnings.filterwarnings(action, category=ShapeWarning)
        with thread_warnings(ShapeWarning):
            pass
        with warnings.catch_warnings(record=True) as shown:
            if action == "error":
                with pytest.raises(ShapeWarning):
                    _mesh_note()
            else:
                _mesh_note()
        assert shown == []


def test_a_blanket_filter_still_gives_way_to_the_notes_of_a_block():
    # The app's banners need corrkit's notes even under PYTHONWARNINGS=ignore (unchanged behaviour).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with thread_warnings() as notes:
            _mesh_note()
        assert notes == ["a mesh note"]


def test_evaluation_keeps_every_public_name_it_had_before_the_split():
    # corrkit.evaluation's docstring says the geodesic module's public names are importable from it,
    # as they were before tidy16 moved them to corrkit.geodesics.
    import corrkit.evaluation as evaluation
    import corrkit.geodesics as geodesics

    for name in ("HeatGeodesics", "all_pairs_geodesics", "geodesic_distances_from", "geodesic_solver",
                 "geodesic_cache_dir", "GEODESIC_CACHE_VERSION"):
        assert getattr(evaluation, name) is getattr(geodesics, name), name


def test_summary_csv_writes_the_unmatched_count_exactly():
    # 'unmatched' (round 16) is a count of map lines; summary.csv printed every metric with '.6g', so a
    # scan of 1,234,567 unmatched target vertices read '1.23457e+06' there (summary.json had it right).
    from corrkit.batch_output import csv_row

    row = csv_row({"metrics": {"unmatched": 1_234_567, "mean_error": 0.0123456789}})
    assert row["unmatched"] == "1234567"
    assert row["mean_error"] == "0.0123457"
