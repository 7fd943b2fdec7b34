"""Connected components of a loaded shape: floating debris is dropped, large pieces are kept.

A scan often comes with stray bits (a few triangles or points floating off the surface), and some
models are several large pieces (clothing, separate parts). :func:`split_components` decides, from
the component label of every vertex, which vertices to keep:

- with ``keep_largest``, only the largest component;
- otherwise every component with at least ``min_component`` times the vertices of the largest one
  (:data:`MIN_COMPONENT`, the ``--min-component`` option of the CLI); smaller ones are *debris* and
  are dropped, with a message that says how many were dropped and how many vertices they held.

The vertices of dropped components get ``-1`` in every exported map, in the file's vertex order
(:attr:`corrkit.shape.Shape.dropped`). When two or more large components remain, they are matched
as they are (the spectral matching treats each separately, so a map may jump between them), and the
message says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Components with fewer vertices than this fraction of the largest one are debris (dropped).
MIN_COMPONENT = 0.1


@dataclass
class ComponentDecision:
    """``keep (n,) bool`` over the vertices, and the messages for the user (``warnings``, ``report``)."""

    keep: np.ndarray
    warnings: list[str]
    report: list[str]


def split_components(labels: np.ndarray, min_component: float = MIN_COMPONENT,
                     keep_largest: bool = False, unit: str = "vertices") -> ComponentDecision:
    """Which vertices to keep given their component ``labels (n,)``; see the module docstring.

    ``unit`` names what is counted in the messages (``vertices`` or ``points``).
    """
    from .errors import ParameterError

    if not 0 <= float(min_component) <= 1:
        raise ParameterError(f"min_component must be in [0, 1], got {min_component}",
                             fix="Give a fraction of the largest component's size, e.g. 0.1 (0 keeps every piece).")
    labels = np.asarray(labels, dtype=np.int64)
    sizes = np.bincount(labels)
    n_comp = int((sizes > 0).sum())
    order = np.argsort(-sizes, kind="stable")
    largest = int(order[0])
    if n_comp <= 1:
        return ComponentDecision(np.ones(len(labels), dtype=bool), [], [])
    shown = ", ".join(str(int(s)) for s in sizes[order[:5]]) + (", ..." if n_comp > 5 else "")
    if keep_largest:
        keep = labels == largest
        msg = f"kept the largest of {n_comp} connected components ({int(keep.sum())} {unit})"
        return ComponentDecision(keep, [], [msg])
    big = sizes >= float(min_component) * sizes[largest]
    keep = big[labels]
    dropped = n_comp - int(big.sum())
    out_warn, out_report = [], []
    if dropped:
        lost = int((~keep).sum())
        msg = (f"dropped {dropped} small connected component{'s' if dropped > 1 else ''} ({lost} {unit} in "
               f"total, each under {100 * float(min_component):g}% of the largest piece's {int(sizes[largest])}); "
               f"their {unit} get -1 in exported maps. Keep them with --min-component 0 "
               "(min_component=0 in Python)")
        out_warn.append(msg)
        out_report.append(f"dropped {dropped} small connected components ({lost} {unit})")
    kept = int(big.sum())
    if kept > 1:
        kept_sizes = ", ".join(str(int(s)) for s in sizes[order[:kept]][:5])
        out_warn.append(
            f"has {kept} large connected components ({kept_sizes} {unit}; all sizes: {shown}); they are matched "
            "as they are: the spectral matching treats each piece separately, so a map may jump between "
            "them. Use --keep-largest (keep_largest_component=True in Python) to match only the largest")
    return ComponentDecision(keep, out_warn, out_report)
