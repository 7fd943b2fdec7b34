"""Manifest of the wavelet refiners: IFM (Liu et al. 2022) and MWP (Hu et al. 2021)."""

from dataclasses import replace

from corrkit.registry import Needs, Param, PluginSpec

from .partial_params import PARTIAL, PARTIAL_BOUNDARY, PARTIAL_KEEP_START, PARTIAL_RATIO
from .refiners import K_MAX, LANDMARK_WEIGHT, SEED

_SAMPLES = Param(
    "samples", "int", None,
    "run the iterations on this many Euclidean farthest-point samples and recover the dense map once "
    "at the end (the accelerated variant, e.g. 500; none: all vertices)",
    low=10, optional=True, at_most=("vertices",),
)
_N_SCALES = Param("n_scales", "int", 7, "number of Meyer filters L+1 (one scaling kernel and L wavelets)",
                  low=2, high=20)
_DIRECTION = Param(
    "direction", "choice", "adjoint",
    "pointwise step: 'pushforward' matches rows of Phi_N C* to Phi_M (Eq. 11 of Liu et al.), 'adjoint' "
    "matches Phi_N to rows of Phi_M C*^T (ZoomOut's form)",
    choices=("adjoint", "pushforward"),
)
_FILTER_CHOICES = ("both", "fmap", "off")
_WHY = ("It was measured without effect or losing on FAUST_r training pairs, or never chosen (docs/ifm.md): "
        "remove it from the command or preset.")
# Options deleted from the product, with the value both refiners now always use.
_RETIRED = (
    Param("sinkhorn_tol", "float", 0.0, f"Sinkhorn runs sinkhorn_iters iterations. {_WHY}"),
    Param("sinkhorn_reverse", "str", "uncovered", f"The kernel support always covers every source vertex. {_WHY}"),
    Param("marginals", "str", "area", f"The marginals are the vertex areas (uniform on samples). {_WHY}"),
)
_RETIRED_IFM = (
    *_RETIRED,
    Param("lmax", "str", "current", f"Each frame uses the largest eigenvalue in use. {_WHY}"),
    Param("final_pointwise", "str", "auto",
          "With samples, the dense map is recovered by nearest neighbour when smooth steps follow, else by the "
          f"Sinkhorn filter. {_WHY}"),
    Param("bijective", "bool", False, f"The bijectivity term was neutral to negative at twice the cost. {_WHY}"),
    Param("filter_until", "int", None, f"The wavelet filter applies at every size. {_WHY}", optional=True),
    Param("smooth_scale", "str", "finer", f"The heat time is measured on the finer mesh. {_WHY}"),
)


def _sinkhorn_params(method_default: str, eps_default: float = 0.01) -> tuple[Param, ...]:
    return (
        Param("pointwise", "choice", method_default,
              "pointwise solver: fast Sinkhorn filter (Pai et al., CVPR 2021) or nearest neighbour",
              choices=("sinkhorn", "nn")),
        Param("sinkhorn_knn", "int", 10, "nearest neighbours per vertex in the sparse Sinkhorn kernel",
              low=1, high=200, at_most=("samples", "vertices")),
        Param("sinkhorn_eps", "float", eps_default,
              "entropic regularisation, relative to the mean kernel cost (0.01 chosen on FAUST_r training pairs)",
              low=1e-6, high=100.0),
        Param("sinkhorn_iters", "int", 20, "Sinkhorn iterations (0: nearest neighbour)", low=0, high=10000),
    )


MANIFEST = [
    PluginSpec(
        kind="refiner",
        name="ifm",
        label="IFM (incremental functional maps)",
        description=(
            "Incremental functional maps with multiscale spectral manifold wavelets (Liu et al., "
            "'Incremental functional maps based on multiscale spectral manifold wavelets', The Visual "
            "Computer 2022, Algorithm 1): grows the map from k0 to k_max, alternating a pointwise map by "
            "the fast Sinkhorn filter (Pai et al., CVPR 2021) and a functional map filtered by a Meyer tight "
            "wavelet frame (Leonardi & Van De Ville, IEEE TSP 2013; Eq. 13). Set samples=500 for the "
            "accelerated variant (IFM*) and topological_noise for the section 5.3 schedules. By default, "
            "two Dirichlet-energy-aware steps at k_max follow (our extension, chosen on FAUST_r training "
            "shapes; smooth_steps=0 gives the paper's method alone)."
        ),
        target="corrkit.ifm:ifm_refiner",
        params=(
            K_MAX,
            Param("k_step", "int", 5, "basis growth per iteration", low=1, high=100),
            _N_SCALES,
            _DIRECTION,
            Param("filter", "choice", "both",
                  "where the wavelet filter is applied: Eq. 13 and the C* of Eq. 11 ('both', the paper), "
                  "Eq. 13 only ('fmap'), nowhere ('off': ZoomOut's update with the chosen solver)",
                  choices=_FILTER_CHOICES),
            *_sinkhorn_params("sinkhorn"),
            replace(_SAMPLES, at_least=("k_max",)),  # the sampled basis needs at least k_max rows
            SEED,
            Param("topological_noise", "bool", False,
                  "grow k_M and k_N on different schedules chosen by eigenvalue ranges (section 5.3 of Liu "
                  "et al.), for shapes with topological noise"),
            Param("k_limit_M", "int", None,
                  "topological_noise: source eigenvalues searched, computed by the refiner (none: 1.5 k_max)",
                  low=2, high=2000, optional=True),
            Param("smooth_steps", "int", 2,
                  "extension: extra iterations at k_max whose pointwise step also matches the heat-smoothed "
                  "image of the current map (a Dirichlet-energy-aware step; cf. Magnet et al. 3DV 2022); "
                  "0 = the paper's Algorithm 1 alone",
                  low=0, high=50),
            Param("smooth_weight", "float", 30.0, "weight of the smoothed-coordinates term", low=0.0),
            Param("smooth_time", "float", 2.0,
                  "heat time of the smoothing, in squared mean edge lengths of the finer mesh", low=0.0),
            Param("smooth_candidates", "int", 32,
                  "smooth steps: search each match among this many source vertices nearest in space to the "
                  "smoothed image (0: among all; a local search, much faster at scale)", low=0, high=10000),
            LANDMARK_WEIGHT,
            PARTIAL,
            PARTIAL_RATIO,
            PARTIAL_KEEP_START,
            PARTIAL_BOUNDARY,
        ),
        needs=Needs(eigenpairs=("k_max",)),
        retired=_RETIRED_IFM,
    ),
    PluginSpec(
        kind="refiner",
        name="mwp",
        label="MWP (wavelet preservation, fixed k)",
        description=(
            "Multiscale spectral manifold wavelets preservation (Hu et al., 'Efficient deformable shape "
            "correspondence via multiscale spectral manifold wavelets preservation', CVPR 2021): the "
            "wavelet-filtered functional map update (Eq. 13 of Liu et al. 2022) iterated at a fixed basis "
            "size, with nearest-neighbour pointwise maps by default."
        ),
        target="corrkit.ifm:mwp_refiner",
        params=(
            Param("k", "int", None, "basis size (none: the initial map's size)", low=2, high=1000, optional=True,
                  at_most=("vertices",)),
            Param("iterations", "int", 10, "maximum number of iterations", low=1, high=1000),
            _N_SCALES,
            _DIRECTION,
            Param("filter", "choice", "fmap", "where the wavelet filter is applied (see ifm)",
                  choices=_FILTER_CHOICES),
            *_sinkhorn_params("nn", 0.1),
            replace(_SAMPLES, at_least=("k", "init_k")),
            SEED,
            LANDMARK_WEIGHT,
        ),
        needs=Needs(eigenpairs=("k",)),
        retired=_RETIRED,
    ),
]
