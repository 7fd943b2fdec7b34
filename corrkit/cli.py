"""The ``corrkit`` command line. Imports nothing heavy until a command runs."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from . import __version__


def _plugin_help(kind: str) -> str:
    from .registry import registry

    lines = []
    for spec in registry().of_kind(kind):
        lines.append(f"  {spec.name}: {spec.title}")
        for p in spec.params:
            lines.append(f"      {p.describe()}")
    return "\n".join(lines)


class _LazyEpilogParser(argparse.ArgumentParser):
    """Builds the plugin option listing from the declarations only when help is printed."""

    epilog_kinds: tuple[str, ...] = ()

    def format_help(self) -> str:
        if self.epilog_kinds and not self.epilog:
            parts = ["--set NAME=VALUE sets a refiner parameter; --set init.NAME=VALUE an initialiser one.",
                     "Parameters declared by the plugins:"]
            for kind in self.epilog_kinds:
                parts.append(f"{kind}s:\n{_plugin_help(kind)}")
            self.epilog = "\n".join(parts)
        return super().format_help()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    from .cli_match import add_cloud_normals_argument, add_min_component_argument, positive_int

    parser = argparse.ArgumentParser(
        prog="corrkit",
        description="Dense correspondences between deformable 3D shapes (incremental functional maps).",
    )
    parser.add_argument("--version", action="version", version=f"corrkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_LazyEpilogParser)

    m = sub.add_parser("match", help="match two meshes and write the point-to-point map",
                       description="Match SOURCE and TARGET; write, for every TARGET vertex (file order), "
                       "its matched SOURCE vertex.\n\n"
                       "Output paths are checked before the work; all outputs are written atomically at the end\n"
                       "and never over an input. Exit status: 0 done, 2 a user error, 1 an internal error,\n"
                       "130/143 after SIGINT/SIGTERM. Input limits: CORRKIT_MAX_MESH_BYTES (2G),\n"
                       "CORRKIT_MAX_FILE_BYTES (256M), CORRKIT_MAX_LANDMARKS (1000); see docs/reliability.md.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    m.epilog_kinds = ("initialiser", "refiner")
    m.add_argument("source", help="source mesh (OFF, PLY, OBJ, STL) or point cloud "
                   "(PLY or OBJ without faces, XYZ, PTS, PCD)")
    m.add_argument("target", help="target mesh (OFF, PLY, OBJ, STL) or point cloud "
                   "(PLY or OBJ without faces, XYZ, PTS, PCD)")
    m.add_argument("--landmarks", metavar="FILE", help="landmark pairs 'source target' per line, 0-based")
    m.add_argument("--landmarks-one-based", action="store_true", help="the landmark file is 1-based")
    m.add_argument("--init", default="fmap", help="initialiser plugin (default fmap)")
    m.add_argument("--refine", default="zoomout",
                   help="refiner plugin: nn, icp, zoomout, ifm, mwp, ... (default zoomout)")
    m.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="plugin parameter (repeatable); prefix init. for the initialiser")
    m.add_argument("--out", metavar="MAP", help="write the map here (.txt or .npy)")
    m.add_argument("--one-based", action="store_true", help="write 1-based indices (default 0-based)")
    m.add_argument("--fmap", metavar="FILE", help="also write the functional map C (.npy or text)")
    m.add_argument("--export", metavar="DIR", help="write every export into DIR: both maps (text + .npy), C, "
                   "coloured PLY meshes, landmarks (.txt, .pp), per-step metrics (CSV, PNG) and the session")
    m.add_argument("--session", metavar="FILE", help="write the session file (JSON) here; reopen it in the app "
                   "or re-export it with 'corrkit export'")
    m.add_argument("--confidence", metavar="FILE", help="write the map's confidence, one value in [0, 1] per "
                   "TARGET vertex (file order, 1 = reliable), computed without ground truth")
    m.add_argument("--suggestions", metavar="FILE", help="write the TARGET vertices (0-based, file order) where one "
                   "more landmark pair would help most, most useful first")
    m.add_argument("--n-suggestions", type=positive_int, default=5, metavar="N",
                   help="how many suggestions (default 5)")
    m.add_argument("--gt", metavar="FILE", nargs="+",
                   help="ground truth to report the error: a map (same format as --out), or the source's and "
                        "the target's .vts files (FAUST layout: line k of both is one point; 1-based)")
    m.add_argument("--gt-one-based", action="store_true", help="the ground-truth map is 1-based")
    m.add_argument("--keep-largest", action="store_true", help="keep only the largest connected component")
    add_min_component_argument(m)
    m.add_argument("--laplacian", choices=("auto", "cotan", "robust"), default="auto",
                   help="Laplace-Beltrami operator of meshes: cotan, robust (Sharp & Crane 2020, for "
                   "non-manifold meshes) or auto (default); point clouds always use the robust one")
    add_cloud_normals_argument(m)
    m.add_argument("--threads", type=positive_int, help="most threads any stage uses (default: all cores for the "
                   "eigensolver and large products, one for small products)")
    m.add_argument("--quiet", action="store_true", help="no progress output")
    m.add_argument("--debug", action="store_true", help="show tracebacks")

    # bench and gui parse their own options (in modules that are only imported when they run)
    b = sub.add_parser("bench", help="benchmark methods on a dataset from identical initial maps", add_help=False)
    b.add_argument("rest", nargs=argparse.REMAINDER)

    e = sub.add_parser("export", help="re-export a saved session (maps, C, PLY, landmarks, metrics)",
                       description="Read SESSION (checking that its mesh files are unchanged) and write its exports "
                       "into DIR. Indices are in the mesh files' vertex order; text headers state the index base.")
    e.add_argument("session", help="session file written by the app or 'corrkit match --session'")
    e.add_argument("out", help="folder to write into")
    e.add_argument("--only", metavar="NAMES", help="comma-separated exporters (default: all with data; see "
                   "'corrkit plugins')")
    e.add_argument("--one-based", action="store_true", help="1-based indices in the text map files")
    e.add_argument("--x", choices=("k", "step"), default="k", help="x-axis of the metric plots (default k)")
    e.add_argument("--debug", action="store_true", help="show tracebacks")

    p = sub.add_parser("plugins", help="list the plugins and their parameters")
    p.add_argument("--debug", action="store_true", help="show tracebacks")

    from .batch_cli import add_parser as add_batch_parser

    add_batch_parser(sub)

    g = sub.add_parser("gui", help="open the desktop app (same options as corrkit-app)", add_help=False)
    g.add_argument("rest", nargs=argparse.REMAINDER)
    return parser


def route_parameters(items: Sequence[str], init_spec: Any, refine_spec: Any) -> tuple[dict[str, str], dict[str, str]]:
    """Route ``NAME=VALUE`` items to the initialiser or the refiner by their declared names.

    ``init.NAME`` and ``refine.NAME`` force a side; a bare name goes to the refiner if it declares it, else
    to the initialiser. Raises :class:`~corrkit.errors.ParameterError` for malformed or unknown names. Shared by
    ``corrkit match --set`` and ``corrkit-app --set``.
    """
    from .errors import ParameterError

    inames, rnames = {p.name for p in init_spec.params}, {p.name for p in refine_spec.params}
    init_params: dict[str, str] = {}
    refine_params: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        if key.startswith("init."):
            init_params[key[5:]] = value
        elif key.startswith("refine."):
            refine_params[key[7:]] = value
        elif key in rnames:
            refine_params[key] = value
        elif key in inames:
            init_params[key] = value
        else:
            raise ParameterError(
                f"unknown parameter '{key}' for refiner '{refine_spec.name}' and initialiser '{init_spec.name}'",
                fix=f"Known: {', '.join(sorted(rnames | inames))}. See 'corrkit match --help'.",
            )
    return init_params, refine_params


def _split_sets(items: Sequence[str], init_name: str, refine_name: str) -> tuple[dict[str, str], dict[str, str]]:
    """Route ``--set`` items (see :func:`route_parameters`) and check every value against its declaration."""
    from .registry import registry

    reg = registry()
    ispec, rspec = reg.get("initialiser", init_name), reg.get("refiner", refine_name)
    init_params, refine_params = route_parameters(items, ispec, rspec)
    # Validate now, so a typo fails before any heavy work.
    ispec.resolve(init_params)
    rspec.resolve(refine_params)
    return init_params, refine_params


def cmd_export(args: argparse.Namespace) -> int:
    """``corrkit export``: re-export a saved session (all files written together at the end)."""
    from .atomicio import check_output_folder, output_transaction, protected_inputs
    from .cli_match import _test_hook
    from .export import bundle_from_session, read_session, run_exporters

    check_output_folder(args.out, "OUT")
    session = read_session(args.session)
    for note in session.notes:
        print(f"corrkit: note: {note}", file=sys.stderr)
    inputs = {"session file": args.session, "source mesh": session.source, "target mesh": session.target,
              **{f"ground-truth file {i + 1}": g for i, g in enumerate(session.ground_truth)}}
    with protected_inputs(inputs), output_transaction():
        bundle = bundle_from_session(session)
        names = [n.strip() for n in args.only.split(",") if n.strip()] if args.only else None
        written = run_exporters(bundle, args.out, names,
                                params={"maps": {"one_based": args.one_based}, "metrics": {"x": args.x}})
        _test_hook("after-write")
    print(f"corrkit: wrote {len(written)} files into {args.out}")
    return 0


def cmd_plugins(args: argparse.Namespace) -> int:
    """``corrkit plugins``: list every plugin with its parameters, then clashes, broken plugins and
    declarations that disagree with their implementation."""
    from .registry import KINDS, PluginWarning, check_signature, registry

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)  # listed below instead
        reg = registry()
    for kind in KINDS:
        specs = reg.of_kind(kind)
        print(f"{kind}s:")
        if not specs:
            print("  (none)")
        for s in specs:
            print(f"  {s.name}: {s.title}  [{s.source}]")
            print(f"      {s.description}")
            for p in s.params:
                print(f"      - {p.describe()}")
        for qualified, s in reg.shadowed(kind):
            print(f"  {qualified}: {s.title}  [{s.source}; its plain name '{s.name}' is the built-in's, so only "
                  f"this qualified name selects it]")
    problems = list(reg.problems)
    for s in [*reg, *(spec for kind in KINDS for _, spec in reg.shadowed(kind))]:
        if not s.is_builtin:  # the built-ins are checked by the test suite
            problems += check_signature(s)
    for problem in problems:
        print(f"warning: {problem}", file=sys.stderr)
    return 0


def _format_warning(message, category, filename, lineno, line=None) -> str:
    return f"corrkit: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``corrkit`` command; returns the exit status (see :func:`_guarded`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["gui"]:
        from corrkit_app.main import main as app_main

        return app_main(argv[1:])
    install_signal_handlers()
    try:  # a signal while modules import or arguments parse: the same exit as during the work
        return _main(argv)
    except KeyboardInterrupt as exc:
        return _interrupted(exc)


def _main(argv: list[str]) -> int:
    from .allocator import tune_allocator

    tune_allocator()
    debug = "--debug" in argv
    if argv[:1] == ["bench"]:
        def bench() -> int:
            from .bench_cli import main as bench_main

            return bench_main([a for a in argv[1:] if a != "--debug"])

        return _guarded(bench, debug)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return 0
    from .batch_cli import run as cmd_batch
    from .cli_match import cmd_match

    commands = {"match": cmd_match, "plugins": cmd_plugins, "export": cmd_export, "batch": cmd_batch}
    return _guarded(lambda: commands[args.command](args), debug)


#: Exit statuses after a signal: 128 + the signal number, as shells report them.
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


def _raise_terminated(signum, frame) -> None:
    from .errors import Terminated

    raise Terminated()


def install_signal_handlers() -> None:
    """SIGTERM unwinds like Ctrl-C (SIGINT), so both leave every output as it was; main thread only."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    if signal.getsignal(signal.SIGINT) is signal.SIG_DFL:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _interrupted(exc: KeyboardInterrupt) -> int:
    """``corrkit: interrupted`` on stderr; the exit status of the signal."""
    from .errors import Terminated

    terminated = isinstance(exc, Terminated)
    print(f"corrkit: interrupted{' (SIGTERM)' if terminated else ''}", file=sys.stderr)
    return EXIT_SIGTERM if terminated else EXIT_SIGINT


def _guarded(run, debug: bool) -> int:
    """Run a command; a user error becomes one line on stderr (a traceback only with --debug).

    Exit statuses: 0 success, 2 a user error (bad file, parameter or output path), 1 an internal
    error, 130 after SIGINT (Ctrl-C) and 143 after SIGTERM, with ``corrkit: interrupted``.
    """
    from .errors import CorrkitError

    warnings.formatwarning = _format_warning
    try:
        return int(run() or 0)
    except CorrkitError as exc:
        if debug:
            raise
        print(f"corrkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except Exception as exc:  # an unexpected failure: one line, traceback with --debug
        if debug:
            raise
        print(f"corrkit: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
