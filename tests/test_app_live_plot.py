"""The workbench's live plot and error colours with real widgets: per-step colours, the mean error
over all ground-truth rows, intrinsic measures without ground truth, sampled and dense values
kept apart.

Runs use IFM* (``ifm`` with ``samples=500``) on a copy of the bundled sample pair.
"""

from __future__ import annotations

import numpy as np
import pytest
from workbench_fixtures import choose_refiner, open_sample_pair, wait_for_step, wait_until_idle

pytestmark = [pytest.mark.gui, pytest.mark.usefixtures("warm_sample_cache")]  # (the tests are about the window)


def test_error_colours_follow_each_step(qtbot, window, sample_copy):
    from corrkit.evaluation import geodesic_errors, mean_geodesic_error
    from corrkit.geodesics import geodesic_solver

    open_sample_pair(qtbot, window, sample_copy)
    window.set_color_mode("error")
    qtbot.waitUntil(lambda: window.colouring.errors is not None, timeout=60000)  # the loaded ground truth itself
    wb, m = window.workbench, window.model
    choose_refiner(window, "ifm*", k_max=40)
    solver = geodesic_solver(m.source)
    for i in range(3):
        wb.panel.step_button.click()
        wait_for_step(qtbot, wb, i)
        res = wb.controller.last
        ev = window.colouring.errors
        # the worker's errors colour the target at once: no geodesic task per step
        assert window.colouring.error_task is None and ev.key == (id(m.p2p), id(m.gt))
        np.testing.assert_array_equal(window.views[1].colors, ev.colors)
        # one error per ground-truth row, as corrkit.evaluation defines it; the legend, the status
        # bar and the plot's metric row show the same mean
        want = geodesic_errors(m.p2p, m.gt.source, m.gt.target, distances=solver, area=m.source.area)
        np.testing.assert_allclose(ev.errors, want, rtol=1e-5, atol=1e-7)
        mean = mean_geodesic_error(m.p2p, m.gt.source, m.gt.target, distances=solver, area=m.source.area)
        assert ev.mean == pytest.approx(mean, rel=1e-5)
        assert ev.mean == pytest.approx(res.metrics["mean_error"], rel=1e-9)
        assert f"mean {ev.mean:.4f} over {m.gt.n_rows} ground-truth points" in window.legend.text
        assert f"mean error {ev.mean:.4f}" in window.status_label.text()
    assert "Geodesic error" in window.legend.text


def test_mean_error_over_all_rows_when_the_steps_estimate_it(qtbot, window, sample_copy):
    """With more ground-truth sources than the per-step evaluator keeps, steps say "≈" and the
    finished run reports the mean over every row, which the error legend shows too."""
    from corrkit.evaluation import mean_geodesic_error
    from corrkit.geodesics import geodesic_solver

    open_sample_pair(qtbot, window, sample_copy)
    wb, m = window.workbench, window.model
    wb.controller.evaluator_sources = 100
    choose_refiner(window, "ifm*", k_max=35)
    wb.panel.step_button.click()
    wait_for_step(qtbot, wb, 0)
    assert "mean error ≈" in window.status_label.text() and "estimate from" in window.status_label.text()
    wb.panel.resume_button.click()
    wait_until_idle(qtbot, wb)
    last = wb.controller.last
    assert last.state.final and last.errors_exact and len(last.errors) == m.gt.n_rows
    solver = geodesic_solver(m.source)
    mean = mean_geodesic_error(m.p2p, m.gt.source, m.gt.target, distances=solver, area=m.source.area)
    assert last.mean_error == pytest.approx(mean, rel=1e-9)
    assert f"mean error {mean:.4f}" in window.status_label.text() and "≈" not in window.status_label.text()
    window.set_color_mode("error")
    assert window.colouring.errors is not None and window.colouring.error_task is None  # the run's values
    assert f"mean {mean:.4f} over {m.gt.n_rows} ground-truth points" in window.legend.text


def test_without_ground_truth_the_plot_shows_intrinsic_measures(qtbot, window, mesh_pair):
    from app_fixtures import open_and_wait

    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    wb = window.workbench
    assert window.model.gt is None and wb.plot.shown_metric == "coverage"
    choose_refiner(window, "zoomout", k_max=40, k_step=5)
    wb.panel.run_button.click()
    wait_until_idle(qtbot, wb)
    rows = wb.controller.history
    assert len(rows) == wb.plot.point_count() == 3
    assert all(np.isnan(r["mean_error"]) and 0 < r["coverage"] <= 1 and r["smoothness"] > 0 for r in rows)
    # the steps carry the map's mean confidence, which Auto now shows (higher is better)
    assert all(0 <= r["confidence"] <= 1 for r in rows) and wb.plot.shown_metric == "confidence"
    assert "higher is better" in wb.plot.plot.getAxis("left").labelText
    lo, hi = wb.plot.plot.getViewBox().viewRange()[1]  # a fraction: never a 1e-4 wiggle filling the plot
    assert hi - lo >= 0.05 and lo >= -0.01 and hi <= 1.01
    assert not wb.plot.tabs.isTabEnabled(1)  # no CQC without ground truth
    for metric in ("coverage", "smoothness", "energy_per_k"):
        wb.plot.set_metric(metric)
        assert wb.plot.point_count() == 3
    wb.plot.set_metric("mean_error")
    assert wb.plot.point_count() == 0


def test_plot_keeps_sampled_and_dense_values_apart_with_plain_axes(qtbot, window, sample_copy):
    """IFM* computes its energy on the samples until the smooth steps, which work on every vertex:
    the two form separate series (never one joined curve), the energy is divided by k_N, the axis
    title says which way is better, and the axes show plain numbers; x = iteration works too."""
    from corrkit_app.plot_panel import AXIS_TITLES

    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    choose_refiner(window, "ifm*", k_max=30, k_step=10)
    wb.panel.run_button.click()
    wait_until_idle(qtbot, wb)
    rows = wb.controller.runs_rows(wb.plot.current)
    flags = [r["energy_sampled"] for r in rows]
    assert flags[0] and not flags[-1] and sum(not f for f in flags) == 2  # the two smooth steps
    plot = wb.plot
    plot.set_metric("energy_per_k")
    series = plot.series()
    assert len(series["sampled"][0]) == sum(flags) and len(series["dense"][0]) == 2
    np.testing.assert_allclose(series["dense"][1], [r["energy"] / r["k_N"] for r in rows if not r["energy_sampled"]])
    assert plot.plot.getAxis("left").labelText == AXIS_TITLES["energy_per_k"]
    # the energy per k still grows with k on many pairs: its title claims no direction
    assert "better" not in AXIS_TITLES["energy_per_k"] and "equal k" in AXIS_TITLES["energy_per_k"]
    for name in ("left", "bottom"):
        assert not plot.plot.getAxis(name).autoSIPrefix
    plot.set_x("step")
    x_dense, _ = plot.series()["dense"]
    np.testing.assert_array_equal(x_dense, [r["step"] for r in rows if not r["energy_sampled"]])
    assert plot.plot.getAxis("bottom").labelText == "iteration"
    # every other metric is computed on the dense map: one series
    plot.set_metric("coverage")
    assert len(plot.series()["sampled"][0]) == 0 and len(plot.series()["dense"][0]) == len(rows)
