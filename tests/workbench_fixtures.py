"""Fixtures for the workbench tests (pipeline panel, runs, plot, exports): the bundled sample pair
in a private folder, and the steps every such test takes (open it, choose a refiner, wait for a
step or the end). Registered in ``tests/conftest.py`` (``pytest_plugins``).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest


@pytest.fixture
def sample_copy(tmp_path):
    """The bundled sample pair copied to a private folder (sessions may be tampered with)."""
    from corrkit.samples import sample_pair

    folder = tmp_path / "sample"
    folder.mkdir()
    return {k: shutil.copy(p, folder / p.name) for k, p in sample_pair().items()}


def open_sample_pair(qtbot, window, files):
    """Open the sample pair with its ground truth and five landmarks, and wait until it is loaded."""
    window.open_pair(files["source"], files["target"], gt=[files["gt"]], landmarks=[files["landmarks"]])
    qtbot.waitUntil(lambda: not window.loading, timeout=60000)
    assert window.model.has_pair and window.model.gt is not None and len(window.model.landmarks) == 5


def choose_refiner(window, key, **values):
    """Select the refiner ``key`` in the pipeline panel, with ``values`` over its form's overrides."""
    panel = window.workbench.panel
    assert panel.refiner_chooser.select(key)
    if values:
        c = panel.refiner_chooser.current()
        c.form.set_values({**c.overrides, **values})


def wait_for_step(qtbot, wb, step, timeout=60000):
    """Wait until the workbench has shown step ``step`` of the run."""
    qtbot.waitUntil(lambda: wb.controller.last is not None and wb.controller.last.state.step >= step,
                    timeout=timeout)


def wait_until_idle(qtbot, wb, timeout=120000):
    """Wait until the workbench's run has ended."""
    qtbot.waitUntil(lambda: wb.idle, timeout=timeout)


def assert_target_colours_follow_map(window):
    """The target view's colours are the source colours pulled back through the current map."""
    from corrkit_app.colors import pull_back

    tv = window.views[1]
    np.testing.assert_array_equal(tv.colors, pull_back(window.colouring.source_colors, window.model.p2p))


def run_small_zoomout(qtbot, window):
    """Run ZoomOut to k = 30 (steps of 10) to the end: a quick finished map, as before an export."""
    choose_refiner(window, "zoomout", k_max=30, k_step=10)
    window.workbench.panel.run_button.click()
    wait_until_idle(qtbot, window.workbench)


def run_ifm_star(qtbot, window, **values):
    """Run IFM* (``ifm`` on 500 samples) to the end, with ``values`` in its form."""
    choose_refiner(window, "ifm*", **values)
    window.workbench.panel.run_button.click()
    wait_until_idle(qtbot, window.workbench)
    assert window.workbench.controller.last.state.final
