"""The plugin registry: declarations readable without importing the plugins' heavy code.

A plugin package exposes, through the entry-point group ``corrkit.plugins``, a list of
:class:`PluginSpec` (its *manifest*). A spec names the plugin's kind, name, description and
:class:`Param` declarations, and points to its implementation as a ``"module:attribute"`` string
that is imported only when the plugin runs. The CLI and the GUI build their option forms from the
declarations, so no plugin writes a form by hand.

Kinds and their call signatures (``M`` = source :class:`~corrkit.shape.Shape`, ``N`` = target):

- ``descriptor``: ``fn(shape, landmarks=None, **params) -> (n, d) array`` of per-vertex features.
- ``initialiser``: ``fn(M, N, landmarks, **params) -> corrkit.maps.InitialMap``; ``landmarks`` is an
  ``(l, 2)`` array of cleaned vertex indices ``[source, target]`` or None.
- ``refiner``: ``fn(M, N, init, **params) -> Iterator[corrkit.maps.RefineState]``, yielding the
  state after every step; the last state yielded is the result.
- ``exporter``: ``fn(result, path, **params) -> list[Path]``, writing files.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import ParameterError, PluginError

KINDS = ("descriptor", "initialiser", "refiner", "exporter")
ENTRY_POINT_GROUP = "corrkit.plugins"
_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "choice": str}


@dataclass(frozen=True)
class Param:
    """A declared plugin parameter.

    ``type`` is one of ``int``, ``float``, ``bool``, ``str``, ``choice``. ``low``/``high`` bound
    numbers (inclusive), ``choices`` lists the values of a ``choice``. ``optional`` allows ``None``
    (written ``none`` on the command line).
    """

    name: str
    type: str
    default: Any
    help: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    optional: bool = False

    def __post_init__(self):
        if self.type not in _TYPES:
            raise ValueError(f"parameter {self.name}: unknown type {self.type}")

    def coerce(self, value: Any, plugin: str = "") -> Any:
        """Convert ``value`` (possibly a command-line string) to this parameter's type and check it."""
        where = f"{plugin}: " if plugin else ""
        if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "null", "")):
            if self.optional:
                return None
            raise ParameterError(f"{where}parameter '{self.name}' needs a value", fix=self.help)
        try:
            if self.type == "bool":
                if isinstance(value, str):
                    low = value.strip().lower()
                    if low in ("1", "true", "yes", "on"):
                        out: Any = True
                    elif low in ("0", "false", "no", "off"):
                        out = False
                    else:
                        raise ValueError(value)
                else:
                    out = bool(value)
            elif self.type == "int":
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError(value)
                out = int(str(value).strip()) if isinstance(value, str) else int(value)
            elif self.type == "float":
                out = float(value)
            else:
                out = str(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"{where}parameter '{self.name}' must be {self.type}, got {value!r}", fix=self.help
            ) from None
        if self.type in ("int", "float"):
            if self.low is not None and out < self.low or self.high is not None and out > self.high:
                raise ParameterError(
                    f"{where}parameter '{self.name}' = {out} is outside [{self.low}, {self.high}]",
                    fix=self.help,
                )
        if self.type == "choice" and out not in self.choices:
            raise ParameterError(
                f"{where}parameter '{self.name}' must be one of {', '.join(self.choices)}, got {out!r}"
            )
        return out

    def describe(self) -> str:
        """One line: name, type, default, range and help."""
        rng = ""
        if self.choices:
            rng = " {" + "|".join(self.choices) + "}"
        elif self.low is not None or self.high is not None:
            rng = f" [{'' if self.low is None else self.low}..{'' if self.high is None else self.high}]"
        opt = " or none" if self.optional else ""
        return f"{self.name} ({self.type}{opt}{rng}, default {self.default!r}): {self.help}"


@dataclass(frozen=True)
class PluginSpec:
    """The declaration of one plugin: what it is, its parameters and where its code lives."""

    kind: str
    name: str
    description: str
    target: str  # "package.module:callable", imported only by load()
    params: tuple[Param, ...] = ()
    label: str = ""
    source: str = field(default="", compare=False)  # the entry point that declared it

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"plugin {self.name}: unknown kind {self.kind}")

    @property
    def title(self) -> str:
        """Human label (defaults to the name)."""
        return self.label or self.name

    def param(self, name: str) -> Param:
        """The declaration of parameter ``name``."""
        for p in self.params:
            if p.name == name:
                return p
        known = ", ".join(p.name for p in self.params) or "none"
        raise ParameterError(f"{self.kind} '{self.name}' has no parameter '{name}' (known: {known})")

    def resolve(self, values: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Defaults overridden by ``values``, each coerced and checked against its declaration."""
        out = {p.name: p.default for p in self.params}
        for key, value in (values or {}).items():
            out[key] = self.param(key).coerce(value, plugin=self.name)
        return out

    def load(self) -> Callable[..., Any]:
        """Import and return the implementation."""
        module, _, attr = self.target.partition(":")
        try:
            obj: Any = importlib.import_module(module)
            for part in attr.split("."):
                obj = getattr(obj, part)
        except Exception as exc:
            raise PluginError(f"{self.kind} '{self.name}' could not be loaded from {self.target} ({exc})") from exc
        return obj


class Registry:
    """All plugins found through entry points (or added by hand)."""

    def __init__(self, specs: Iterable[PluginSpec] = ()):
        self._specs: dict[tuple[str, str], PluginSpec] = {}
        self.problems: list[str] = []
        for s in specs:
            self.add(s)

    def add(self, spec: PluginSpec) -> None:
        """Register ``spec`` (a later spec with the same kind and name replaces an earlier one)."""
        self._specs[(spec.kind, spec.name)] = spec

    def get(self, kind: str, name: str) -> PluginSpec:
        """The spec of ``kind`` called ``name``; raises :class:`PluginError` listing the known ones."""
        try:
            return self._specs[(kind, name)]
        except KeyError:
            known = ", ".join(self.names(kind)) or "none"
            raise PluginError(f"no {kind} called '{name}' (available: {known})") from None

    def names(self, kind: str) -> list[str]:
        """Names of the plugins of one kind, in registration order."""
        return [n for (k, n) in self._specs if k == kind]

    def of_kind(self, kind: str) -> list[PluginSpec]:
        """Specs of one kind."""
        return [s for (k, _), s in self._specs.items() if k == kind]

    def __iter__(self):
        return iter(self._specs.values())


def discover() -> Registry:
    """Collect every manifest of the ``corrkit.plugins`` entry-point group.

    An entry point resolves to a :class:`PluginSpec`, a list of them, or a callable returning
    either. A broken third-party entry point is recorded in ``Registry.problems``, not raised.
    """
    from importlib.metadata import entry_points

    reg = Registry()
    # Built-ins first, so a third-party plugin cannot shadow one by loading earlier.
    eps = sorted(entry_points(group=ENTRY_POINT_GROUP),
                 key=lambda e: (not e.value.startswith("corrkit_plugins"), e.name))
    for ep in eps:
        try:
            obj = ep.load()
            if callable(obj) and not isinstance(obj, PluginSpec):
                obj = obj()
            specs = [obj] if isinstance(obj, PluginSpec) else list(obj)
            for s in specs:
                if not isinstance(s, PluginSpec):
                    raise TypeError(f"{s!r} is not a PluginSpec")
                reg.add(PluginSpec(**{**s.__dict__, "source": f"{ep.name} = {ep.value}"}))
        except Exception as exc:  # one bad plugin must not break the others
            reg.problems.append(f"plugin entry point '{ep.name}' ({ep.value}) failed to load: {exc}")
    return reg


_REGISTRY: Registry | None = None


def registry(refresh: bool = False) -> Registry:
    """The process-wide registry, discovered on first use."""
    global _REGISTRY
    if _REGISTRY is None or refresh:
        _REGISTRY = discover()
    return _REGISTRY
