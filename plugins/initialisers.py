"""Manifest of the built-in initialisers."""

from corrkit.registry import Needs, Param, PluginSpec

from .descriptors import DESCRIPTOR_FILE, DESCRIPTOR_K, LANDMARK_ENERGIES, N_DESCRIPTORS, SUBSAMPLE
from .partial_params import PARTIAL, PARTIAL_RATIO

MANIFEST = [
    PluginSpec(
        kind="initialiser",
        name="fmap",
        label="Descriptor functional map",
        description=(
            "A k x k functional map fitted to descriptors (WKS, HKS, features from a file or a descriptor "
            "plugin) and landmark-centred kernels, "
            "with Laplacian commutativity, descriptor commutativity (Nogneng & Ovsjanikov, "
            "'Informative descriptor preservation via commutativity', CGF 2017) and the "
            "orientation-preserving term (Ren et al., 'Continuous and orientation-preserving "
            "correspondences via functional maps', SIGGRAPH Asia 2018), solved exactly as one linear "
            "system (Ovsjanikov et al., 'Functional maps', SIGGRAPH 2012). With fewer than five landmarks it searches "
            "several hypotheses over the signs of the first eigenfunctions (in the spirit of Smooth Shells, "
            "Eisenberger et al., CVPR 2020) and keeps the one ground-truth-free scores prefer."
        ),
        target="corrkit.initial:descriptor_fmap",
        params=(
            # The fit solves a k^2 x k^2 system: about 48 k^4 bytes at its peak (2 GB at k = 80).
            Param("k", "int", 30, "size of the initial functional map (k x k)", low=2, high=80, at_most=("vertices",)),
            Param("descriptor", "choice", "wks",
                  "descriptor plugin: wks, hks, file (features from a .npy per shape, see descriptor_file) or "
                  "any installed one; it receives the parameters below of the same names",
                  choices=("wks", "hks", "file")),
            DESCRIPTOR_K,
            N_DESCRIPTORS,
            SUBSAMPLE,
            LANDMARK_ENERGIES,
            # The only term that is not homogeneous in C: with w_desc = 0 the fit is C = 0 (a constant map).
            Param("w_desc", "float", 1.0, "weight of descriptor preservation (must be > 0)", low=0.0,
                  low_exclusive=True),
            Param("w_lap", "float", 1e-2, "weight of Laplacian commutativity", low=0.0),
            Param("w_comm", "float", 1.0, "weight of descriptor commutativity", low=0.0),
            Param("w_orient", "float", 1.0, "weight of the orientation-preserving term", low=0.0),
            Param("orientation", "bool", True, "use the orientation-preserving term (avoids left-right flips)"),
            DESCRIPTOR_FILE,
            Param("search", "choice", "auto",
                  "search several initial hypotheses (fits with priors on the signs of the first "
                  "eigenfunctions, each refined coarsely on samples) and keep the best by ground-truth-free "
                  "scores; auto: with at most four landmarks (a few do not rule out a mirrored map)",
                  choices=("auto", "on", "off")),
            Param("hypotheses", "int", 32,
                  "search: number of sign hypotheses besides the plain fit (32 = all signs of eigenfunctions "
                  "2-6)", low=1, high=256),
            Param("seed", "int", 0, "search: seed of the farthest-point samples", low=0),
            Param("confidence_finalists", "int", 2,
                  "search without landmarks: refine the winner by IFM* (500 samples) and, when the confidence "
                  "model does not trust its map (mean below 0.8), also the next distinct candidates up to this "
                  "many in all, keeping the most confident; 0 or 1: off", low=0, high=5),
            Param("escalate_below", "float", 0.7,
                  "search without landmarks: when even the kept map's confidence is below this, also probe the "
                  "reverse direction's search and the search on another descriptor (WKS for HKS, HKS for any "
                  "other), keeping the most confident map; 0: off (off too without the confidence check, "
                  "confidence_finalists 0 or 1)", low=0.0, high=1.0),
            PARTIAL,
            PARTIAL_RATIO,
            Param("w_slant", "float", 1.0,
                  "partial matching: weight of the slanted-diagonal penalty on C (Rodola et al. 2017)", low=0.0),
            Param("partial_start", "choice", "auto",
                  "partial matching: auto starts from the landmarks' geodesic distances when two or more "
                  "landmarks lie on the part (far better than the descriptor fit on FAUST_r cuts), else fits "
                  "the partial functional map; pfm always fits it",
                  choices=("auto", "pfm")),
            Param("partial_anchors", "int", 16,
                  "partial matching, landmark start: extra anchors grown from the landmarks (each a "
                  "cycle-consistent match far from the anchors so far; 0: the landmarks alone)", low=0, high=64),
            Param("partial_hypotheses", "choice", "branched",
                  "partial matching, landmark start: alternatives scored against it without ground truth "
                  "(geodesic distortion and side agreement; the best is kept): 'branched' the mirror image, "
                  "each landmark left out in turn and, with two landmarks, the anchors' growth with each of its "
                  "first three far anchors matched to its second mode (kept only if it is a different map), each "
                  "scored after a cheap partial IFM (a partial source: the mirror image only, scored as it is); "
                  "'refined' the same without the branches; 'all' the landmarks alone too, scored as they are; "
                  "'mirror' only the mirror image; 'off' none",
                  choices=("branched", "refined", "all", "mirror", "off")),
        ),
        # 50: the hypothesis search refines on samples up to 50 eigenfunctions (corrkit.hypotheses.SEARCH_K_END)
        needs=Needs(eigenpairs=("k", "descriptor_k", 50), plugins=(("descriptor", "descriptor"),)),
    ),
]
