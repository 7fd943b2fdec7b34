"""Round 15: vertex clouds matched with a variant of the estimated normals' signs (a study; not the product).

Runs ``benchmarks/point_clouds.py`` (``--variants vertices``) with
:func:`corrkit.orientation.estimate_normals` replaced:

- ``signoracle``: the product's normals, each sign set by the mesh's vertex normal (ground truth:
  the ceiling of any sign repair; the directions stay the PCA ones);
- ``meshnormals``: the mesh's vertex normals, directions and signs (ground truth), through the
  estimated-normal path (agreement filter, guard and weights), unlike ``vertices_normals``.

    python benchmarks/pc15_normal_variants.py signoracle --only 50-67,50-57 --variants vertices \
        --partial off --out benchmarks/results/pc15/signoracle.jsonl

Every other argument is ``point_clouds.py``'s. The records carry ``normal_variant``.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_clouds  # noqa: E402


def _key(P: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(P, dtype=np.float64).tobytes()).hexdigest()


def use_variant(name: str) -> None:
    """Replace corrkit.orientation.estimate_normals for this process by the variant ``name``."""
    from corrkit import orientation
    from corrkit.geometry import vertex_normals

    original = orientation.estimate_normals
    mesh_normals: dict[str, np.ndarray] = {}
    for i in range(100):
        mesh = ic.load_shape(i)
        mesh_normals[_key(mesh.vertices)] = (i, vertex_normals(mesh.vertices, mesh.faces))

    def variant(P: np.ndarray, k: int = 12) -> np.ndarray:
        if name == "meshnormals":
            return mesh_normals[_key(P)][1].copy()
        N = original(P, k)
        if name == "signoracle":
            _, Nm = mesh_normals[_key(P)]
            return N * np.where((N * Nm).sum(1) < 0, -1.0, 1.0)[:, None]
        raise ValueError(name)

    orientation.estimate_normals = variant


def main() -> None:
    name, rest = sys.argv[1], sys.argv[2:]
    use_variant(name)
    original_run_pair = point_clouds.run_pair

    def run_pair(*a, **kw):
        rec = original_run_pair(*a, **kw)
        rec["normal_variant"] = name
        return rec

    point_clouds.run_pair = run_pair
    point_clouds.main(rest)


if __name__ == "__main__":
    main()
