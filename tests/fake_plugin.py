"""A third-party plugin installed only through an entry point (a dist-info folder on sys.path)."""

from __future__ import annotations

import textwrap
from pathlib import Path

MODULE = '''
"""A tiny third-party corrkit plugin: its manifest imports nothing heavy."""
from corrkit.registry import Param, PluginSpec

MANIFEST = [
    PluginSpec(
        kind="refiner",
        name="shuffle-free",
        label="Test refiner",
        description="Returns the initial map unchanged after a number of no-op steps (a test plugin).",
        target="corrkit_testplugin_impl:refine",
        params=(Param("steps", "int", 2, "how many no-op steps", low=1, high=10),
                Param("mode", "choice", "a", "a choice parameter", choices=("a", "b"))),
    ),
    PluginSpec(
        kind="descriptor",
        name="coords",
        label="Test descriptor",
        description="Vertex coordinates and their squares (a test plugin whose declared default is wrong).",
        target="corrkit_testplugin_impl:coords",
        params=(Param("power", "int", 2, "highest power of the coordinates"),),
    ),
]
'''

IMPL = '''
import numpy as np
from corrkit.maps import RefineState, fmap_to_p2p


def refine(source, target, init, steps=2, mode="a"):
    k = min(init.C.shape)
    _, pM = source.eigenbasis(k)
    _, pN = target.eigenbasis(k)
    p2p = fmap_to_p2p(init.C, pM, pN)
    for i in range(steps + 1):
        yield RefineState(i, k, init.C, energy=float(steps - i), final=i == steps, _p2p=p2p)


def coords(shape, landmarks=None, power=3):
    return np.hstack([shape.vertices ** p for p in range(1, power + 1)])
'''


def install_fake_plugin(root: Path) -> Path:
    """Write the plugin module and its dist-info (with the entry point) under ``root``."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "corrkit_testplugin.py").write_text(textwrap.dedent(MODULE))
    (root / "corrkit_testplugin_impl.py").write_text(textwrap.dedent(IMPL))
    info = root / "corrkit_testplugin-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: corrkit-testplugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[corrkit.plugins]\ntestplugin = corrkit_testplugin:MANIFEST\n")
    return root
