"""Manifest of the built-in baseline refiners."""

from corrkit.registry import Needs, Param, PluginSpec

from .partial_params import PARTIAL, PARTIAL_RATIO

_SAMPLES = Param(
    "samples", "int", None, "run on this many farthest-point samples (none: all vertices)",
    low=10, optional=True, at_most=("vertices",),
)
#: Shared by the refiners that sample (ICP, ZoomOut, IFM, MWP).
SEED = Param("seed", "int", 0, "seed of the farthest-point sampling", low=0)
#: Shared by the refiners that grow the basis (ZoomOut, IFM).
K_MAX = Param("k_max", "int", 100, "final basis size", low=2, high=1000, at_most=("vertices",))
#: Shared by every refiner (the default is corrkit.refine.LANDMARK_WEIGHT, chosen on FAUST_r training pairs).
LANDMARK_WEIGHT = Param(
    "landmark_weight", "float", 10.0,
    "how strongly the landmarks steer every pointwise step: the geodesic distances from each landmark, "
    "which correspond on both shapes, join the spectral embedding with this weight (0: pins only). Every "
    "landmark pair is pinned in every step's map whatever the weight",
    low=0.0, high=1000.0,
)

MANIFEST = [
    PluginSpec(
        kind="refiner",
        name="nn",
        label="Nearest neighbour",
        description=(
            "Recovers the pointwise map from the initial functional map by nearest neighbour in the "
            "spectral embedding, without refinement (Ovsjanikov et al., 'Functional maps', 2012). "
            "'pushforward' is Eq. (11) of Liu et al. 2022, 'adjoint' the form used by ZoomOut."
        ),
        target="corrkit.refine:nn_refiner",
        params=(
            Param("direction", "choice", "pushforward", "which form of nearest neighbour",
                  choices=("pushforward", "adjoint")),
            LANDMARK_WEIGHT,
        ),
    ),
    PluginSpec(
        kind="refiner",
        name="icp",
        label="ICP",
        description=(
            "Iterative closest point in the spectral embedding: alternates nearest-neighbour "
            "pointwise maps and the closest orthogonal functional map (Ovsjanikov et al., "
            "'Functional maps: a flexible representation of maps between shapes', SIGGRAPH 2012)."
        ),
        target="corrkit.refine:icp_refiner",
        params=(Param("iterations", "int", 10, "maximum number of iterations", low=1, high=1000),
                _SAMPLES, SEED,
                Param("tol", "float", 1e-10,
                      "stop when the embedding residual changes by less than this fraction of itself", low=0.0),
                LANDMARK_WEIGHT),
    ),
    PluginSpec(
        kind="refiner",
        name="zoomout",
        label="ZoomOut",
        description=(
            "Spectral upsampling: grows the functional map from k0 to k_max, alternating pointwise "
            "and functional maps (Melzi et al., 'ZoomOut: spectral upsampling for efficient shape "
            "correspondence', SIGGRAPH Asia 2019)."
        ),
        target="corrkit.refine:zoomout_refiner",
        params=(
            K_MAX,
            Param("k_step", "int", 1, "basis growth per iteration", low=1, high=100),
            _SAMPLES, SEED, LANDMARK_WEIGHT, PARTIAL, PARTIAL_RATIO,
        ),
        needs=Needs(eigenpairs=("k_max",)),
    ),
]
