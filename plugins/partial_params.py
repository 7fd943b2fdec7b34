"""The ``partial`` parameters shared by the initialiser and the refiners (see corrkit.partial)."""

from corrkit.registry import Param

PARTIAL = Param(
    "partial", "choice", "auto",
    "partial matching (Rodola et al. 2017): 'source' or 'target' names the shape that is a part of the other "
    "(a partial scan, a cut, holes); 'auto' detects it (the smaller shape has under 90 % of the other's area "
    "and clearly more boundary); 'off' matches the shapes as complete. A partial source leaves -1 for target "
    "vertices with no counterpart",
    choices=("auto", "off", "source", "target"),
)
PARTIAL_RATIO = Param(
    "partial_ratio", "float", None,
    "partial matching: the part's area as a fraction of the full shape's (none: measured, which needs both "
    "shapes in the same units)",
    low=0.01, high=1.0, optional=True,
)
PARTIAL_KEEP_START = Param(
    "partial_keep_start", "bool", True,
    "partial matching, IFM, partial target: keep the start instead of the result when the result's geodesic "
    "distortion is worse than the start's by more than 0.03 (IFM sometimes ends worse than a good start)",
)
PARTIAL_BOUNDARY = Param(
    "partial_boundary", "bool", True,
    "partial matching, IFM, partial target (meshes): re-match the part's vertices within 0.05 sqrt(area) of "
    "its cut by their geodesic distances to anchors inside the part (a spectral map is worst next to a cut)",
)
