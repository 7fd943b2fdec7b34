"""What a run of the pipeline is asked to do and what each of its steps gives back (plain Python, no Qt).

:class:`RunSettings` (the plugins and their resolved parameters, as the pipeline panel gives them),
the eigenpairs they need (:func:`eigenpairs_needed`, computed in a child process before a run), and
:class:`StepResult`, one completed step as the :class:`~.run_controller.RunController`'s worker
computed it (map, metrics, errors, confidence).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from corrkit.cloud_normals import DEFAULT_CLOUD_NORMALS


@dataclass
class RunSettings:
    """What one run does: plugin names and parameters (resolved), a label for the plot, and the point
    clouds' estimated normals (:data:`corrkit.cloud_normals.CLOUD_NORMALS`; meshes never change with it)."""

    initialiser: str
    init_params: dict[str, Any]
    refiner: str
    refine_params: dict[str, Any]
    label: str = ""
    cloud_normals: str = DEFAULT_CLOUD_NORMALS


def eigenpairs_needed(settings: RunSettings) -> int:
    """Eigenpairs of each shape the run will ask for, as the plugins declare them.

    The core's rule (:func:`corrkit.pipeline.eigenpairs_needed`); they are computed in a child
    process before the run (see :mod:`.spectral_worker`).
    """
    from corrkit.pipeline import eigenpairs_needed as needed
    from corrkit.registry import registry

    reg = registry()
    return needed(reg.get("initialiser", settings.initialiser), settings.init_params,
                  reg.get("refiner", settings.refiner), settings.refine_params)


@dataclass
class StepResult:
    """One completed step, as computed on the worker."""

    run_id: int
    state: Any  # corrkit.maps.RefineState
    p2p: np.ndarray | None  # dense cleaned map (target -> source)
    metrics: dict[str, Any]
    worker_seconds: float  # refiner step + dense map + metrics
    errors: np.ndarray | None = None  # per ground-truth row used (all rows when errors_exact)
    errors_exact: bool = False  # True when ``errors`` covers every ground-truth row
    gt_rows: int = 0  # number of ground-truth rows
    confidence: np.ndarray | None = None  # (n,) per target vertex, :func:`corrkit.confidence.map_confidence`
    shapes: tuple[Any, Any] | None = None  # the shapes the map was matched on (a cloud's: the normals kept)

    @property
    def mean_error(self) -> float | None:
        """Mean of :attr:`errors` (None without ground truth)."""
        return None if self.errors is None else float(np.mean(self.errors))

    def mean_error_text(self) -> str:
        """``"mean error 0.0123"``, marked as an estimate when not every row was evaluated ("" without)."""
        if self.errors is None:
            return ""
        if self.errors_exact:
            return f"mean error {self.mean_error:.4f}"
        return f"mean error ≈{self.mean_error:.4f} (estimate from {len(self.errors)} of {self.gt_rows} points)"
