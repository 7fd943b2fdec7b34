"""The plugin registry: declarations readable without importing the plugins' heavy code.

A plugin package exposes, through the entry-point group ``corrkit.plugins``, a list of
:class:`PluginSpec` (its *manifest*). A spec names the plugin's kind, name, description and
:class:`Param` declarations, and points to its implementation as a ``"module:attribute"`` string
that is imported only when the plugin runs. The CLI and the GUI build their option forms from the
declarations, so no plugin writes a form by hand.

Kinds and their call signatures (``M`` = source :class:`~corrkit.shape.Shape`, ``N`` = target):

- ``descriptor``: ``fn(shape, landmarks=None, **params) -> (n, d) array`` of per-vertex features
  (``landmarks``: ``(l,)`` cleaned vertex indices of this shape, or None).
- ``initialiser``: ``fn(M, N, landmarks, **params) -> corrkit.maps.InitialMap``; ``landmarks`` is an
  ``(l, 2)`` array of cleaned vertex indices ``[source, target]`` or None.
- ``refiner``: ``fn(M, N, init, **params) -> Iterator[corrkit.maps.RefineState]``, yielding the
  state after every step; the last state yielded is the result.
- ``exporter``: ``fn(result, path, **params) -> list[Path]``, writing files.

Each spec declares its parameters once; :func:`check_signature` checks a declaration against its
implementation's signature (names, defaults, types), so a plugin author can test a manifest, and
``corrkit plugins`` reports the mismatches of third-party plugins. A spec's :class:`Needs` says
what it needs before it runs (e.g. the eigenpairs of each shape), read from its parameter values
without importing its code.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

from .errors import PluginError

# The declarations live in plugin_spec; they are part of this module's API.
from .plugin_spec import (  # noqa: F401
    KINDS,
    POSITIONAL,
    Needs,
    Param,
    ParameterWarning,
    PluginSpec,
    check_signature,
    fit_to_shapes,
)

ENTRY_POINT_GROUP = "corrkit.plugins"

class PluginWarning(UserWarning):
    """A plugin problem that does not stop corrkit (a name clash with a built-in, a broken plugin)."""


#: Qualifier of the built-in plugins in qualified names (``corrkit:zoomout``).
BUILTIN_QUALIFIER = "corrkit"


class Registry:
    """All plugins found through entry points (or added by hand).

    A plugin is found by its name (``zoomout``) or by a qualified name ``<distribution>:<name>``
    (``corrkit:zoomout`` for the built-in, ``my-dist:zoomout`` for a third-party plugin of that
    name). Built-in names belong to the built-ins: a third-party plugin declaring one is kept only
    under its qualified name, and the clash is listed in :attr:`clashes` and :attr:`problems`.
    """

    def __init__(self, specs: Iterable[PluginSpec] = ()):
        self._specs: dict[tuple[str, str], PluginSpec] = {}
        self._qualified: dict[tuple[str, str], PluginSpec] = {}
        self._builtin: set[tuple[str, str]] = set()
        self.problems: list[str] = []
        self.clashes: list[str] = []
        self.broken: list[str] = []
        for s in specs:
            self.add(s)

    def add(self, spec: PluginSpec, qualifier: str = "", builtin: bool = False) -> None:
        """Register ``spec``, also as ``qualifier:name`` when a qualifier is given.

        A later spec with the same kind and name replaces an earlier one, except a built-in
        (``builtin=True``), which a third-party spec never replaces.
        """
        if ":" in spec.name:
            self.problems.append(f"plugin {spec.kind} '{spec.name}' from {spec.source or '?'} was skipped: "
                                 "':' is reserved for qualified names")
            return
        key = (spec.kind, spec.name)
        if qualifier:
            self._qualified[(spec.kind, f"{qualifier}:{spec.name}")] = spec
        if key in self._builtin and not builtin:
            message = (f"the plugin {qualifier or spec.source or '?'} declares the {spec.kind} '{spec.name}', which is "
                       f"a built-in name: '{spec.name}' stays the built-in; use "
                       f"'{qualifier or '<distribution>'}:{spec.name}' to run the third-party one")
            self.clashes.append(message)
            self.problems.append(message)
            return
        if builtin:
            self._builtin.add(key)
        self._specs[key] = spec

    def get(self, kind: str, name: str) -> PluginSpec:
        """The spec of ``kind`` called ``name`` (or a qualified ``dist:name``); raises
        :class:`PluginError` listing the known ones."""
        found = self._specs.get((kind, name)) or self._qualified.get((kind, name))
        if found is not None:
            return found
        known = ", ".join(self.names(kind)) or "none"
        broken = f"; {len(self.broken)} plugin(s) failed to load, see 'corrkit plugins'" if self.broken else ""
        raise PluginError(f"no {kind} called '{name}' (available: {known}{broken})")

    def names(self, kind: str) -> list[str]:
        """Names of the plugins of one kind, in registration order."""
        return [n for (k, n) in self._specs if k == kind]

    def of_kind(self, kind: str) -> list[PluginSpec]:
        """Specs of one kind (the ones their plain name selects)."""
        return [s for (k, _), s in self._specs.items() if k == kind]

    def shadowed(self, kind: str) -> list[tuple[str, PluginSpec]]:
        """``(qualified name, spec)`` of the third-party specs whose plain name is a built-in's."""
        return [(q, s) for (k, q), s in self._qualified.items()
                if k == kind and self._specs.get((k, s.name)) is not s]

    def __iter__(self):
        return iter(self._specs.values())

    def link_plugin_choices(self) -> None:
        """Offer every registered plugin of a kind in the choice parameters that name one.

        A parameter listed in a spec's :attr:`Needs.plugins` (e.g. the initialiser's ``descriptor``)
        declares the built-in choices; installed plugins of that kind are added after them, so the
        CLI accepts them and the app lists them.
        """
        for spec in list(self._specs.values()):
            params = list(spec.params)
            for name, kind in spec.needs.plugins:
                i = next((i for i, p in enumerate(params) if p.name == name and p.type == "choice"), None)
                if i is not None:
                    choices = tuple(dict.fromkeys((*params[i].choices, *self.names(kind))))
                    params[i] = dataclasses.replace(params[i], choices=choices)
            if tuple(params) != spec.params:
                self._replace(spec, dataclasses.replace(spec, params=tuple(params)))

    def _replace(self, old: PluginSpec, new: PluginSpec) -> None:
        """Put ``new`` wherever ``old`` is registered (plain and qualified names), keeping its status."""
        for table in (self._specs, self._qualified):
            for key, value in list(table.items()):
                if value is old:
                    table[key] = new


def _distribution(ep) -> str:
    """The distribution name of an entry point (for qualified names), else the entry point's name."""
    dist = getattr(ep, "dist", None)
    name = getattr(dist, "name", None) if dist is not None else None
    return str(name or ep.name).strip().replace(" ", "-") or ep.name


class _SignalWatch:
    """Notes whether SIGINT or SIGTERM really arrived while plugins are imported (main thread only),
    so that a plugin raising KeyboardInterrupt by itself is told apart from a real Ctrl-C."""

    def __init__(self):
        self.seen = False
        self.active = False
        self.previous: dict[int, Any] = {}

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is not threading.main_thread():
            return self
        self.active = True
        for sig in (signal.SIGINT, signal.SIGTERM):
            old = signal.getsignal(sig)
            if callable(old):
                self.previous[sig] = old
                signal.signal(sig, self._note(old))
        return self

    def _note(self, old):
        def handler(signum, frame):
            self.seen = True
            return old(signum, frame)

        return handler

    def __exit__(self, *exc):
        import signal

        for sig, old in self.previous.items():
            signal.signal(sig, old)
        return False

    def real(self, exc: BaseException) -> bool:
        """True if ``exc`` must propagate: a real interrupt (or one we cannot tell apart)."""
        return isinstance(exc, KeyboardInterrupt) and (self.seen or not self.active)


def discover() -> Registry:
    """Collect every manifest of the ``corrkit.plugins`` entry-point group.

    An entry point resolves to a :class:`PluginSpec`, a list of them, or a callable returning
    either. A broken entry point (any exception, including ``SystemExit`` and a
    ``KeyboardInterrupt`` the plugin raises itself) is recorded in ``Registry.broken`` and
    ``Registry.problems``, not raised; a real Ctrl-C still stops discovery.
    """
    from importlib.metadata import entry_points

    reg = Registry()
    # Built-ins first, so a third-party plugin cannot shadow one by loading earlier.
    eps = sorted(entry_points(group=ENTRY_POINT_GROUP),
                 key=lambda e: (not e.value.startswith("corrkit_plugins"), e.name))
    with _SignalWatch() as watch:
        for ep in eps:
            builtin = ep.value.startswith("corrkit_plugins")
            qualifier = BUILTIN_QUALIFIER if builtin else _distribution(ep)
            try:
                obj = ep.load()
                if callable(obj) and not isinstance(obj, PluginSpec):
                    obj = obj()
                specs = [obj] if isinstance(obj, PluginSpec) else list(obj)
                for s in specs:
                    if not isinstance(s, PluginSpec):
                        raise TypeError(f"{s!r} is not a PluginSpec")
                checked = [PluginSpec(**{**s.__dict__, "source": f"{ep.name} = {ep.value}"}) for s in specs]
            except BaseException as exc:  # noqa: BLE001 - one bad plugin must not break the others
                if watch.real(exc):
                    raise
                message = (f"plugin entry point '{ep.name}' ({ep.value}) is broken and was skipped: "
                           f"{type(exc).__name__}: {exc}")
                reg.broken.append(message)
                reg.problems.append(message)
                continue
            for s in checked:
                reg.add(s, qualifier, builtin)
    return reg


_REGISTRY: Registry | None = None


def registry(refresh: bool = False) -> Registry:
    """The process-wide registry, discovered on first use."""
    global _REGISTRY
    if _REGISTRY is None or refresh:
        _REGISTRY = discover()
        _REGISTRY.link_plugin_choices()
        import warnings

        for clash in _REGISTRY.clashes:  # once per discovery
            warnings.warn(clash, PluginWarning, stacklevel=2)
    return _REGISTRY
