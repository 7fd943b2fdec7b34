"""Manifest of the built-in initialisers."""

from corrkit.registry import Param, PluginSpec

MANIFEST = [
    PluginSpec(
        kind="initialiser",
        name="fmap",
        label="Descriptor functional map",
        description=(
            "A k x k functional map fitted to WKS (or HKS) descriptors and landmark-centred kernels, "
            "with Laplacian commutativity, descriptor commutativity (Nogneng & Ovsjanikov, "
            "'Informative descriptor preservation via commutativity', CGF 2017) and the "
            "orientation-preserving term (Ren et al., 'Continuous and orientation-preserving "
            "correspondences via functional maps', SIGGRAPH Asia 2018), solved exactly as one linear "
            "system (Ovsjanikov et al., 'Functional maps', SIGGRAPH 2012)."
        ),
        target="corrkit.initial:descriptor_fmap",
        params=(
            Param("k", "int", 30, "size of the initial functional map (k x k)", low=2, high=200),
            Param("descriptor", "choice", "wks", "point descriptor", choices=("wks", "hks")),
            Param("descriptor_k", "int", 100, "eigenpairs used to compute the descriptors", low=2, high=1000),
            Param("n_descriptors", "int", 100, "energies (WKS) or times (HKS) computed", low=1, high=1000),
            Param("subsample", "int", 5, "keep every n-th descriptor column", low=1, high=100),
            Param("landmark_energies", "int", 16, "kernels per landmark", low=1, high=200),
            Param("w_desc", "float", 1.0, "weight of descriptor preservation", low=0.0),
            Param("w_lap", "float", 1e-2, "weight of Laplacian commutativity", low=0.0),
            Param("w_comm", "float", 1.0, "weight of descriptor commutativity", low=0.0),
            Param("w_orient", "float", 1.0, "weight of the orientation-preserving term", low=0.0),
            Param("orientation", "bool", True, "use the orientation-preserving term (avoids left-right flips)"),
        ),
    ),
]
