"""Manifest of the built-in descriptors (implementation: :mod:`corrkit.descriptors`).

A descriptor is called as ``fn(shape, landmarks=None, **params) -> (n, d)`` per-vertex features.
The ``fmap`` initialiser runs the one its ``descriptor`` parameter names, passing on its own
parameters of the same names (``descriptor_k``, ``n_descriptors``, ``subsample``,
``landmark_energies``, ``descriptor_file``).
"""

from corrkit.registry import Needs, Param, PluginSpec

# Declared once here; the fmap initialiser declares the same objects to pass them on.
DESCRIPTOR_K = Param("descriptor_k", "int", 100, "eigenpairs used to compute the descriptors", low=2, high=1000,
                     at_most=("vertices",))
N_DESCRIPTORS = Param("n_descriptors", "int", 100, "energies (WKS) or times (HKS) computed", low=1, high=1000)
SUBSAMPLE = Param("subsample", "int", 5, "keep every n-th descriptor column", low=1, high=100)
LANDMARK_ENERGIES = Param("landmark_energies", "int", 16, "kernels per landmark", low=1, high=200)
DESCRIPTOR_FILE = Param(
    "descriptor_file", "str", "{stem}.npy",
    "descriptor=file: each shape's feature file; {stem} is the mesh file's name without extension and a "
    "relative path starts in the mesh's folder ('{stem}.npy': tr_reg_080.npy beside tr_reg_080.off); it holds "
    "an (n, d) .npy array whose row i is vertex i of the mesh file (0-based, file order)",
)


def _spectral(name: str, label: str, description: str) -> PluginSpec:
    return PluginSpec(
        kind="descriptor", name=name, label=label, description=description,
        target=f"corrkit.descriptors:{name}_descriptor",
        params=(DESCRIPTOR_K, N_DESCRIPTORS, SUBSAMPLE, LANDMARK_ENERGIES),
        needs=Needs(eigenpairs=("descriptor_k",)),
    )


MANIFEST = [
    _spectral("wks", "Wave kernel signature",
              "Wave kernel signature (Aubry, Schlickewei & Cremers, ICCV Workshops 2011) at log-spaced energies, "
              "plus WKS kernels centred at each landmark."),
    _spectral("hks", "Heat kernel signature",
              "Heat kernel signature (Sun, Ovsjanikov & Guibas, SGP 2009) at log-spaced times, plus heat kernels "
              "centred at each landmark."),
    PluginSpec(
        kind="descriptor", name="file", label="Descriptors from a file",
        description="Per-vertex features read from one .npy file per shape (for example learned features such "
                    "as DiffusionNet's), one row per vertex of the mesh file in its order, plus WKS kernels "
                    "centred at each landmark.",
        target="corrkit.descriptors:file_descriptor",
        params=(DESCRIPTOR_FILE, DESCRIPTOR_K, LANDMARK_ENERGIES),
        needs=Needs(eigenpairs=("descriptor_k",)),
    ),
]
