"""The options of ``corrkit bench`` and its entry point; the benchmark itself is :mod:`corrkit.bench`.

This module imports :mod:`corrkit.bench` inside its functions, because ``bench`` re-exports
:func:`main`, :func:`add_arguments` and :func:`run_from_args` for its callers.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any


def _kv(items: Sequence[str] | None) -> dict[str, str]:
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep:
            from .errors import ParameterError

            raise ParameterError(f"expected name=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``corrkit bench`` options to ``parser`` (a sub-parser of the CLI)."""
    from .bench import DEFAULT_METHODS, SETTINGS
    from .cli_match import positive_int

    parser.add_argument("--dataset", default="faust_r",
                        help="dataset folder, or a name under $CORRKIT_DATASETS (default faust_r)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--pairs", metavar="FILE", help="pair list: 'source target' per line (names or numbers)")
    group.add_argument("--test-split", action="store_true", help="all 190 pairs among shapes 80-99")
    parser.add_argument("--methods", default=",".join(DEFAULT_METHODS),
                        help="comma-separated: init, nn, icp, zoomout, name:key=value:... (default init,icp,zoomout)")
    parser.add_argument("--settings", default=",".join(SETTINGS), help="landmarks,auto (default both)")
    parser.add_argument("--init", default="fmap", help="initialiser plugin (default fmap)")
    parser.add_argument("--init-set", action="append", metavar="NAME=VALUE",
                        help="initialiser parameter (both settings)")
    parser.add_argument("--auto-set", action="append", metavar="NAME=VALUE",
                        help="initialiser parameter for the automatic setting only")
    parser.add_argument("--landmark-rows", metavar="I,J,...",
                        help="0-based .vts rows used as landmarks (default 1,4537,307,3,783)")
    parser.add_argument("--json", metavar="OUT", help="write all results as JSON")
    parser.add_argument("--plots", metavar="DIR", help="write CQC and error-vs-iteration PNGs here")
    parser.add_argument("--threads", type=positive_int, help="BLAS threads in every stage (default: as corrkit match)")
    parser.add_argument("--limit", type=positive_int, help="only the first N pairs")
    parser.add_argument("--jobs", type=positive_int, default=1,
                        help="pairs benchmarked at once in worker processes (default 1; each gets one thread)")
    parser.add_argument("--no-curves", action="store_true", help="skip the per-iteration error curves")
    parser.add_argument("--eig-cache", action="store_true",
                        help="read eigenbases from the disk cache (faster, but the eigenbasis stage is then not timed)")
    parser.add_argument("--markdown", metavar="OUT", help="also write the table as Markdown")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def run_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Run :func:`run_bench` from parsed :func:`add_arguments` options."""
    from .bench import parse_methods, run_bench
    from .bench_report import format_markdown
    from .datasets import CorrespondenceDataset

    pairs = None
    if args.pairs or args.test_split:
        d = CorrespondenceDataset(args.dataset)
        pairs = d.read_pairs(args.pairs) if args.pairs else d.test_split_pairs()
    settings = [s for s in args.settings.split(",") if s.strip()]
    result = run_bench(
        args.dataset, pairs, args.methods, settings,
        json_out=args.json, init_name=args.init,
        landmark_rows=[int(x) for x in args.landmark_rows.split(",")] if args.landmark_rows else None,
        init_params=_kv(args.init_set),
        auto_init_params=_kv(args.auto_set), curves=not args.no_curves, plot_dir=args.plots,
        eig_cache=args.eig_cache, threads=args.threads, limit=args.limit, quiet=args.quiet, jobs=max(1, args.jobs),
    )
    if args.markdown:
        labels = [m.label for m in parse_methods(args.methods)]
        baseline = "zoomout" if "zoomout" in labels else None
        from .atomicio import write_text

        write_text(args.markdown, format_markdown(result["summary"], settings, labels, baseline) + "\n")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    """``corrkit bench`` as a function: parse ``argv`` (without the program name), run, return 0."""
    from . import bench
    from .atomicio import check_output_file, check_output_folder, output_transaction

    parser = add_arguments(argparse.ArgumentParser(prog="corrkit bench", description=bench.__doc__.splitlines()[0]))
    args = parser.parse_args(argv)
    check_output_file(args.json, "--json")  # before hours of work, not after
    check_output_file(args.markdown, "--markdown")
    check_output_folder(args.plots, "--plots")
    with output_transaction():  # the JSON, the table and the plots change together or not at all
        run_from_args(args)
    return 0
