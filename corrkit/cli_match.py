"""``corrkit match``: one pair from the command line, its checks, progress and outputs.

The parser lives in :mod:`corrkit.cli`; this module runs the command. Output paths are checked
before any work, every file is written in one output transaction (all or nothing), and the
confidence and suggested landmarks are written in the target file's vertex order.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any


def positive_int(text: str) -> int:
    """An argparse type: a whole number of at least 1 (``--threads 0`` or ``--limit -1`` had silent
    meanings: one thread, every pair but the last)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def add_min_component_argument(parser: argparse.ArgumentParser) -> None:
    """``--min-component``, declared once for ``corrkit match`` and ``corrkit batch``."""
    parser.add_argument("--min-component", type=float, metavar="FRACTION", default=None,
                        help="drop connected components with fewer vertices (points) than FRACTION of the largest "
                        "one: floating debris; their vertices get -1 in the maps (default 0.1; 0 keeps every piece)")


def add_cloud_normals_argument(parser: argparse.ArgumentParser) -> None:
    """``--cloud-normals``, declared once for ``corrkit match`` and ``corrkit batch`` (:mod:`corrkit.cloud_normals`)."""
    from .cloud_normals import CLOUD_NORMALS, CLOUD_NORMALS_HELP, DEFAULT_CLOUD_NORMALS

    parser.add_argument("--cloud-normals", choices=tuple(CLOUD_NORMALS), default=DEFAULT_CLOUD_NORMALS,
                        help=CLOUD_NORMALS_HELP)


class _Progress:
    """Stage lines and a refinement bar (tqdm) on stderr; nothing with ``--quiet``.

    The bar's total is the step count the refiner declares (``state.info["total_steps"]``); without
    one it counts steps. It writes to stderr whether or not that is a terminal, so logs keep the
    final ``done/total`` line.
    """

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.start = time.perf_counter()
        self._bar: Any = None

    def stage(self, text: str) -> None:
        if not self.quiet:
            self.close()
            print(f"[{time.perf_counter() - self.start:6.2f}s] {text}", file=sys.stderr, flush=True)

    def step(self, state: Any) -> None:
        if self.quiet:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=state.info.get("total_steps") or None, desc="  refine", unit="step",
                             file=sys.stderr, dynamic_ncols=True, leave=True)
        self._bar.update(state.step - self._bar.n)
        self._bar.set_postfix_str(f"k={state.k} energy={state.energy:.4g}", refresh=False)
        if state.final:
            self.close()

    def close(self) -> None:
        """End the bar (after the last step, or when the run stops early)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _match_inputs(args: argparse.Namespace) -> dict[str, str | None]:
    """The input files of ``corrkit match``, by what they are (outputs must not overwrite them)."""
    gt = list(args.gt or [])
    names = ["ground-truth file"] if len(gt) < 2 else ["source ground-truth file", "target ground-truth file"]
    return {"source mesh": args.source, "target mesh": args.target, "landmark file": args.landmarks,
            **dict(zip(names, gt, strict=False))}


def check_match_outputs(args: argparse.Namespace) -> None:
    """Check every output of ``corrkit match`` before any work (see :mod:`corrkit.atomicio`).

    Each output must be writable (folder exists, is writable, is not a device or a folder) and
    must not be one of the inputs; in the ``--export`` folder, no input may carry the name of a file
    the built-in exporters write.
    """
    from .atomicio import check_output_file, check_output_folder, refuse_clobber

    inputs = _match_inputs(args)
    for option in ("--out", "--fmap", "--session", "--confidence", "--suggestions"):
        path = getattr(args, option[2:])
        if path is not None:
            check_output_file(path, option)
            refuse_clobber(path, option, inputs)
    if args.export is not None:
        folder = check_output_folder(args.export, "--export")
        prefix = f"{Path(args.source).stem}--{Path(args.target).stem}_"
        for label, inp in inputs.items():
            if inp and Path(inp).exists() and Path(os.path.realpath(inp)).parent == folder \
                    and Path(inp).name.startswith(prefix):
                from .atomicio import OutputError

                raise OutputError(f"--export would overwrite the {label} {inp} (exports are named {prefix}*)",
                                  path=args.export, fix="Export into another folder.")


def _estimated_sizes(args: argparse.Namespace, source: Any, target: Any) -> dict[str, int]:
    """Rough sizes of the outputs in bytes (a lower bound), to refuse a full disk before the work."""
    digits = len(str(source.n_file_vertices)) + 1
    maps = target.n_file_vertices * digits
    sizes: dict[str, int] = {}
    if args.out:
        sizes[args.out] = 8 * target.n_file_vertices if args.out.lower().endswith(".npy") else maps
    if args.session:
        sizes[args.session] = maps
    if args.export:
        folder = Path(args.export)
        sizes[str(folder / "maps")] = 2 * maps + 8 * (source.n_file_vertices + target.n_file_vertices)
        sizes[str(folder / "ply")] = 12 * (source.n_file_vertices + target.n_file_vertices)
    return sizes


def cmd_match(args: argparse.Namespace) -> int:
    """``corrkit match``: outputs are checked first, then written together at the end (atomically)."""
    from .atomicio import check_room, output_transaction, protected_inputs
    from .cli import _split_sets

    init_params, refine_params = _split_sets(args.set, args.init, args.refine)
    check_match_outputs(args)
    written: list[str] = []
    with protected_inputs(_match_inputs(args)), output_transaction():
        result, source, target, gt, p2p_file, progress = _run_match_command(args, init_params, refine_params,
                                                                             written, check_room)
    for line in written:
        progress.stage(line)
    if args.debug and "search" in result.init.info:
        from .hypotheses import format_search

        print(format_search(result.init.info["search"]), file=sys.stderr)
    timing = ", ".join(f"{k} {v:.2f}s" for k, v in result.timings.items())
    normals = f"; cloud normals {result.cloud_normals}" if result.cloud_normals else ""
    # source first, as typed; "target -> source" (the map's direction) read as the pair reversed
    print(f"corrkit: matched {source.name} and {target.name} (a {source.name} vertex for each {target.name} "
          f"vertex) with {args.init} + {args.refine}{normals}; {timing}; "
          f"total {sum(result.timings.values()):.2f}s")
    if gt is not None:
        _print_ground_truth_error(result, source, target, gt, p2p_file)
    return 0


def _print_ground_truth_error(result: Any, source: Any, target: Any, gt: tuple[Any, Any], p2p_file: Any) -> None:
    """The final line: mean and median geodesic error and exact matches, over the same measured lines.

    A line is left out when its target vertex has no match in the map (a partial map, a dropped target
    piece: ``-1`` in the map file) or its source vertex was dropped with its piece: the error there
    would be measured at the nearest kept vertex, a point the map could never have matched.
    """
    import numpy as np

    from .evaluation import geodesic_errors
    from .ground_truth import measurable_lines

    gt_source, gt_target = gt
    unmatched = p2p_file[gt_target] < 0
    dropped_source = ~measurable_lines(gt_source, gt_target, source, target) & ~unmatched
    measured = ~unmatched & ~dropped_source
    total = len(gt_target)
    if not measured.any():
        print(f"corrkit: no ground-truth error: none of the {total} ground-truth lines can be measured "
              f"({int(unmatched.sum())} target vertices have no match in the map, {int(dropped_source.sum())} "
              "source vertices are in a dropped piece)")
        return
    err = geodesic_errors(result.p2p, source.file_to_clean[gt_source[measured]],
                          target.file_to_clean[gt_target[measured]], source)
    finite = np.isfinite(err)  # defensive: a distance the solver could not give is no error either
    lines = np.flatnonzero(measured)[finite]
    err = err[finite]
    if not len(lines):
        print(f"corrkit: no ground-truth error: none of the {total} ground-truth lines has a finite geodesic error")
        return
    exact = float(np.mean(p2p_file[gt_target[lines]] == gt_source[lines]))
    left = ""
    if unmatched.any():
        left += (f"; {int(unmatched.sum())} of the {total} ground-truth target vertices have no match in the map "
                 "and are left out")
    if dropped_source.any():
        left += (f"; {int(dropped_source.sum())} of the {total} ground-truth lines have their source vertex in a "
                 "dropped piece and are left out")
    if not finite.all():
        left += f"; {int((~finite).sum())} lines have no finite geodesic error and are left out"
    print(f"corrkit: mean geodesic error {np.mean(err):.4f} (x sqrt(source area)), median "
          f"{np.median(err):.4f}, exact matches {100 * exact:.1f}%{left}")


def _run_match_command(args, init_params, refine_params, written, check_room):
    """Load, match and write the outputs of ``corrkit match`` (inside its output transaction)."""
    from .cancel import cancellable
    from .landmarks import cleaned_landmarks, read_landmarks
    from .mapio import p2p_to_file_order, write_fmap, write_p2p
    from .pipeline import run_match
    from .shape import Shape

    progress = _Progress(args.quiet)
    if args.n_suggestions < 1:
        from .errors import ParameterError

        raise ParameterError(f"--n-suggestions must be at least 1, got {args.n_suggestions}")
    t = time.perf_counter()
    source = Shape.load(args.source, keep_largest_component=args.keep_largest, min_component=args.min_component,
                        laplacian=args.laplacian)
    target = Shape.load(args.target, keep_largest_component=args.keep_largest, min_component=args.min_component,
                        laplacian=args.laplacian)
    t_load = time.perf_counter() - t
    progress.stage(f"loaded {source.name} ({source.n_vertices} vertices) and {target.name} "
                   f"({target.n_vertices} vertices)")
    landmarks = None
    if args.landmarks:
        pairs = read_landmarks(args.landmarks, one_based=args.landmarks_one_based)
        landmarks, keep = cleaned_landmarks(pairs, source, target, args.landmarks, args.landmarks_one_based)
        if not len(landmarks):  # an empty or all-comment file, or all left out: say so rather than match silently
            import warnings

            from .landmarks import LandmarkWarning

            what = f"all its {len(keep)} landmark pairs were left out" if len(keep) else "holds no landmark pairs"
            warnings.warn(f"{args.landmarks}: {what}; matching without landmarks.", LandmarkWarning, stacklevel=2)
        progress.stage(f"{len(landmarks)} landmarks")
    gt = _read_ground_truth(args, source, target) if args.gt else None
    check_room(_estimated_sizes(args, source, target))

    progress.stage(f"initial map ({args.init}) and refinement ({args.refine})")
    exporting = bool(args.export or args.session)
    metrics: list[dict[str, Any]] = []
    metric_time = [0.0]
    evaluator = None
    if exporting and gt is not None:
        from .metrics import GeodesicErrorEvaluator, kept_ground_truth

        # without the dropped target piece's lines, like the final error below
        evaluator = GeodesicErrorEvaluator(source, *kept_ground_truth(gt[0], gt[1], source, target))

    history: list[Any] = []  # dense maps of the last states, for the confidence's stability signal

    def on_step(state: Any) -> None:
        progress.step(state)
        if (args.confidence or args.suggestions) and state.has_dense:
            history[:] = [*history[-3:], state.p2p]
        if exporting:
            from .metrics import step_metrics

            t0 = time.perf_counter()
            metrics.append(step_metrics(state, state.p2p_or_none, source, target, evaluator, run=1, label=args.refine))
            metric_time[0] += time.perf_counter() - t0

    def on_stage(text: str, _fraction: float) -> None:  # the initial map's stages (hypothesis search)
        progress.stage(f"  {text}")
        if text.startswith("hypothesis search"):
            _test_hook("search")  # the signal tests interrupt the search here

    try:
        # nothing to cancel here (Ctrl-C interrupts anywhere); the block only shows the search's stages
        with cancellable(progress=on_stage):
            result = run_match(source, target, landmarks, args.init, init_params, args.refine, refine_params,
                               on_step=on_step, threads=args.threads, cloud_normals=args.cloud_normals)
    finally:
        progress.close()
    if result.cloud_normals:
        progress.stage(f"cloud normals: {result.cloud_normals}")
    result.timings = {"load": t_load, **result.timings}
    if exporting:
        result.timings["refinement"] -= metric_time[0]
        result.timings["metrics"] = metric_time[0]
    p2p_file = p2p_to_file_order(result.p2p, source, target)
    _test_hook("before-write")
    if args.out:
        write_p2p(args.out, p2p_file, one_based=args.one_based, source_name=source.name, target_name=target.name)
        written.append(f"wrote {args.out} ({len(p2p_file)} lines, {'1' if args.one_based else '0'}-based"
                       f"{_unmatched_note(p2p_file)})")
    if args.fmap:
        write_fmap(args.fmap, result.final.C)
        written.append(f"wrote {args.fmap}")
    if args.confidence or args.suggestions:
        _write_quality(args, result, [h for h in history if h is not result.p2p], progress, written)
    if exporting:
        from .export import bundle_from_match, run_exporters, write_session

        names = _landmark_file_names(args.landmarks, len(pairs)) if args.landmarks else []
        bundle = bundle_from_match(result, pairs if args.landmarks else None, names, args.init, init_params,
                                   args.refine, refine_params, metrics,
                                   ground_truth=args.gt,
                                   keep_largest_component=args.keep_largest, min_component=args.min_component,
                                   cloud_normals=args.cloud_normals)  # (argparse: one of the choices)
        if args.export:
            files = run_exporters(bundle, args.export, params={"maps": {"one_based": args.one_based}})
            written.append(f"exported {len(files)} files into {args.export}")
        if args.session:
            write_session(args.session, bundle)
            written.append(f"wrote session {args.session}")
    _test_hook("after-write")
    return result, source, target, gt, p2p_file, progress


def _read_ground_truth(args: argparse.Namespace, source: Any, target: Any) -> tuple[Any, Any]:
    """``--gt`` as aligned file indices ``(gt_source, gt_target)`` (:func:`corrkit.ground_truth.read_ground_truth`):
    one map file (its ``-1`` lines left out) or the source's and the target's ``.vts`` files."""
    from .ground_truth import read_ground_truth

    return read_ground_truth(args.gt, source, target, one_based=True if args.gt_one_based else None)


def _test_hook(point: str) -> None:
    """Pause at ``point`` when ``CORRKIT_TEST_PAUSE=point:seconds`` is set (the signal tests aim there).

    The tests send SIGINT, SIGTERM or SIGKILL while ``corrkit match`` sits between writing its
    temporary output files and renaming them; it prints ``corrkit: paused at <point>`` first.
    """
    spec = os.environ.get("CORRKIT_TEST_PAUSE", "")
    name, _, seconds = spec.partition(":")
    if name == point:
        print(f"corrkit: paused at {point}", file=sys.stderr, flush=True)
        time.sleep(float(seconds or 30))


def _write_quality(args: argparse.Namespace, result: Any, history: list, progress: _Progress,
                   written: list[str]) -> None:
    """``--confidence`` and ``--suggestions``: the map's confidence and the next landmarks, in file order."""
    from .confidence import map_confidence
    from .mapio import confidence_to_file_order, write_confidence, write_suggestions
    from .suggest import suggest_landmarks

    source, target = result.source, result.target
    conf = map_confidence(source, target, result.p2p, result.final.C, result.landmarks, history)
    if args.confidence:
        write_confidence(args.confidence, confidence_to_file_order(conf, target), target.name)
        written.append(f"wrote {args.confidence} (confidence of {target.n_file_vertices} target vertices, mean "
                       f"{conf.mean():.3f})")
    if args.suggestions:
        chosen = suggest_landmarks(target, conf, result.landmarks, args.n_suggestions)
        write_suggestions(args.suggestions, target.to_file_indices(chosen), target.name)
        written.append(f"wrote {args.suggestions} ({len(chosen)} suggested target vertices, 0-based)")


def _landmark_file_names(path: str, count: int) -> list[str]:
    """Names from trailing ``# name`` comments of a landmark pair file (empty when they do not fit)."""
    from .errors import CorrkitError
    from .inputs import read_input_text

    names = []
    try:
        for raw in read_input_text(path, "landmark file").splitlines():
            body, _, comment = raw.partition("#")
            if body.replace(",", " ").strip():
                names.append(comment.strip())
    except CorrkitError:
        return []
    return names if len(names) == count else []


def _unmatched_note(p2p_file) -> str:
    """``"; 1527 of them -1: ..."`` for the summary of a map with unmatched target vertices, else ``""``.

    Without it nothing in ``corrkit match``'s output said that a partial source left part of the target
    unmatched, nor how much of it.
    """
    import numpy as np

    unmatched = int((np.asarray(p2p_file) < 0).sum())
    if not unmatched:
        return ""
    share = unmatched / len(p2p_file)
    share_text = f"{share:.0%}" if share >= 0.005 else "under 1%"  # ".0%" says "0%" for a few lines
    return (f"; {unmatched} of them ({share_text}) -1: target vertices with no counterpart "
            "on the source (a partial source, or a piece dropped at load)")
