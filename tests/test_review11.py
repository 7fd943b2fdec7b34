"""Edge inputs of today's automatic search and partial detection (review of round 11).

Each test failed before its fix: a mesh of fewer vertices than the search's coarse basis size
crashed the search; a partial pair matched with ``partial="off"`` crashed the search's confidence
probe (its IFM* re-detected the part and returned a map in the part's convention); setup.sh's
PEP 668 check refused an install pip would do (pip.conf's break-system-packages) and let one through
that pip refuses (PIP_BREAK_SYSTEM_PACKAGES=0).
"""

import os
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from meshes import icosphere, permuted_copy

from corrkit.pipeline import initial_map
from corrkit.shape import Shape


def test_search_on_a_mesh_with_fewer_vertices_than_its_coarse_basis_size():
    # 42 vertices: the coarse ZoomOut's k_end (50) exceeds the eigenpairs the mesh has
    V, F = icosphere(1)
    V2, F2, perm = permuted_copy(V, F, seed=1)
    M, N = Shape(V, F, "a"), Shape(V2, F2, "b")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # descriptor_k fitted to the 42 vertices
        init = initial_map(M, N, None, "fmap", {})
    search = init.info["search"]
    assert 0 <= search["selected"] < len(search["candidates"])
    assert np.all(np.isfinite(init.C))


def test_the_confidence_probe_matches_a_partial_pair_as_complete_when_partial_is_off(cut_pair):
    full, part, kept, D, lm = cut_pair
    init = initial_map(part, full, None, "fmap", {"partial": "off"})
    assert init.info["partial"] is None
    record = init.info["search"]["confidence"]
    assert record["refined"] and all(0.0 <= v <= 1.0 for v in record["confidence"])


def _pep668_check() -> str:
    """The Python snippet setup.sh runs to decide whether pip would refuse the install."""
    text = (Path(__file__).resolve().parents[1] / "setup.sh").read_text()
    return text.split("<<'PY'\n", 1)[1].split("\nPY\n", 1)[0]


SYSTEM_PYTHON = Path("/usr/bin/python3")


def _system_python_is_managed() -> bool:
    if not SYSTEM_PYTHON.exists():
        return False
    code = ("import os, sysconfig; "
            "print(os.path.exists(os.path.join(sysconfig.get_path('stdlib'), 'EXTERNALLY-MANAGED')))")
    out = subprocess.run([str(SYSTEM_PYTHON), "-c", code], capture_output=True, text=True)
    return out.stdout.strip() == "True"


@pytest.mark.skipif(not _system_python_is_managed(), reason="needs a PEP 668 system Python at /usr/bin/python3")
@pytest.mark.parametrize(("env", "config", "refused"), [
    ({}, "", True),
    ({"PIP_BREAK_SYSTEM_PACKAGES": "1"}, "", False),
    ({"PIP_BREAK_SYSTEM_PACKAGES": "0"}, "", True),  # pip reads 0 as no: it would refuse
    ({}, "[global]\nbreak-system-packages = true\n", False),  # pip.conf's override, which pip honours
])
def test_setup_sh_refuses_only_when_pip_would(tmp_path, env, config, refused):
    conf = tmp_path / "pip.conf"
    conf.write_text(config)
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PIP_", "VIRTUAL_ENV"))}
    run = subprocess.run([str(SYSTEM_PYTHON), "-"], input=_pep668_check(), capture_output=True, text=True,
                         env={**base, "PIP_CONFIG_FILE": str(conf), **env}, timeout=180)
    assert run.returncode == (0 if refused else 1), run.stderr
