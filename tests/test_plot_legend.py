"""The live plot's legend stays clear of the end of the curve it labels."""

from __future__ import annotations


def _legend_in_lower_half(panel) -> bool:
    """Whether the legend's centre lies below the middle of the plot's view box (scene coordinates)."""
    legend = panel.legend.sceneBoundingRect()
    box = panel.plot.getViewBox().sceneBoundingRect()
    return legend.center().y() > box.center().y()


def test_legend_sits_opposite_the_direction_the_curve_improves_in(qtbot):
    from app.plot_panel import PlotPanel

    panel = PlotPanel()
    qtbot.addWidget(panel)
    panel.resize(500, 400)
    panel.show()
    panel.begin_run(1, "ifm")
    for step, (k, conf) in enumerate([(30, 0.8), (40, 0.9), (50, 0.95)]):
        panel.add_point(1, {"step": step, "k": k, "confidence": conf, "coverage": 0.5, "mean_error": 0.05 / (step + 1)})
    panel.set_metric("confidence")  # rises towards the top right: the legend goes bottom right
    qtbot.waitUntil(lambda: _legend_in_lower_half(panel), timeout=2000)
    panel.set_metric("mean_error")  # falls towards the bottom right: the legend goes top right
    qtbot.waitUntil(lambda: not _legend_in_lower_half(panel), timeout=2000)
    panel.set_metric("coverage")
    qtbot.waitUntil(lambda: _legend_in_lower_half(panel), timeout=2000)
