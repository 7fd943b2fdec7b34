"""Plugin declarations: :class:`Param`, :class:`Needs`, :class:`PluginSpec`, and the check of a
declaration against its implementation's signature.

Re-exported by :mod:`corrkit.registry`, which finds the declarations through entry points. Nothing
here imports a plugin's implementation until :meth:`PluginSpec.load` is called, so reading every
manifest stays cheap (``corrkit --help`` is instant).
"""

from __future__ import annotations

import importlib
import inspect
import math
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .errors import ParameterError, PluginError

if TYPE_CHECKING:
    from .registry import Registry

KINDS = ("descriptor", "initialiser", "refiner", "exporter")
# The positional arguments every implementation of a kind takes before its declared parameters.
POSITIONAL = {"descriptor": ("shape", "landmarks"), "initialiser": ("source", "target", "landmarks"),
              "refiner": ("source", "target", "init"), "exporter": ("result", "path")}
_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "choice": str}


@dataclass(frozen=True)
class Param:
    """A declared plugin parameter.

    ``type`` is one of ``int``, ``float``, ``bool``, ``str``, ``choice``. ``low``/``high`` bound
    numbers (inclusive; ``low_exclusive`` makes ``low`` itself invalid, e.g. a weight that must not
    be 0), ``choices`` lists the values of a ``choice``. ``optional`` allows ``None`` (written
    ``none`` on the command line). Floats must be finite. ``at_most`` names sizes the value may not
    exceed once the shapes are known: ``"vertices"`` (the fewer vertices of the two shapes),
    ``"init_k"`` (the initial map's basis size) or another parameter of the same plugin (ignored
    while it is None); a larger value is clipped with a warning. ``at_least`` likewise names sizes
    the value is raised to (see :func:`fit_to_shapes`).
    """

    name: str
    type: str
    default: Any
    help: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    optional: bool = False
    low_exclusive: bool = False
    at_most: tuple[str, ...] = ()
    at_least: tuple[str, ...] = ()

    def __post_init__(self):
        if self.type not in _TYPES:
            raise ValueError(f"parameter {self.name}: unknown type {self.type}")

    def coerce(self, value: Any, plugin: str = "") -> Any:
        """Convert ``value`` (possibly a command-line string) to this parameter's type and check it."""
        where = f"{plugin}: " if plugin else ""
        if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "null", "")):
            if self.optional:
                return None
            raise ParameterError(f"{where}parameter '{self.name}' needs a value", fix=self._fix())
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
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(
                f"{where}parameter '{self.name}' must be {'true or false' if self.type == 'bool' else self.type}"
                f"{self._range_text()}, got {str(value)[:40]!r}",
                fix=self._fix(),
            ) from None
        if self.type == "float" and not math.isfinite(out):
            raise ParameterError(f"{where}parameter '{self.name}' must be a finite number{self._range_text()}, "
                                 f"got {out}", fix=self._fix())
        if self.type in ("int", "float"):
            below = self.low is not None and (out < self.low or (self.low_exclusive and out == self.low))
            if below or self.high is not None and out > self.high:
                raise ParameterError(
                    f"{where}parameter '{self.name}' = {out} is outside {self._interval()}",
                    fix=self._fix(),
                )
        if self.type == "choice" and out not in self.choices:
            raise ParameterError(
                f"{where}parameter '{self.name}' must be one of {', '.join(self.choices)}, got {out!r}",
                fix=self._fix(),
            )
        return out

    def _fix(self) -> str:
        """What to do about a bad value: give one of the declared type and range, with what it means."""
        if self.type == "choice":  # "a choice value" would not say which
            wanted = f"one of {', '.join(self.choices)}"
        elif self.type == "bool":  # "a bool value" would not say how to write one
            wanted = "true or false (also yes/no, on/off, 1/0)"
        else:
            article = "an" if self.type[:1] in "aeiou" else "a"
            wanted = f"{article} {self.type} value{self._range_text()}"
        meaning = f" ('{self.name}': {self.help.rstrip('.')})" if self.help else ""
        return f"Give {wanted}{meaning}."

    def _interval(self) -> str:
        """``[low, high]`` (``(low, high]`` when ``low_exclusive``), empty without bounds."""
        if self.low is None and self.high is None:
            return ""
        return f"{'(' if self.low_exclusive or self.low is None else '['}{'-inf' if self.low is None else self.low}, " \
               f"{'inf)' if self.high is None else str(self.high) + ']'}"

    def _range_text(self) -> str:
        return f" in {self._interval()}" if self._interval() else ""

    def bound(self, names: tuple[str, ...], values: Mapping[str, Any], sizes: Mapping[str, int],
              lowest: bool = True) -> tuple[float | None, str]:
        """The smallest (``lowest``) or largest of the sizes or parameter values ``names``, and what it is."""
        best: tuple[float | None, str] = (None, "")
        for name in names:
            bound = sizes.get(name) if name in sizes else values.get(name)
            if bound is None or isinstance(bound, bool) or not isinstance(bound, (int, float)):
                continue
            what = {"vertices": f"the {bound} vertices of the smaller shape",
                    "init_k": f"the initial map's basis size {bound}"}.get(name, f"{name}={bound}")
            if best[0] is None or (bound < best[0] if lowest else bound > best[0]):
                best = (bound, what)
        return best

    def describe(self) -> str:
        """One line: name, type, default, range and help."""
        rng = ""
        if self.choices:
            rng = " {" + "|".join(self.choices) + "}"
        elif self.low is not None or self.high is not None:
            rng = f" {'(' if self.low_exclusive else '['}{'' if self.low is None else self.low}.." \
                  f"{'' if self.high is None else self.high}]"
        opt = " or none" if self.optional else ""
        return f"{self.name} ({self.type}{opt}{rng}, default {self.default!r}): {self.help}"


class ParameterWarning(UserWarning):
    """A parameter value was changed to fit the shapes (see :func:`fit_to_shapes`)."""


def fit_to_shapes(spec: PluginSpec, values: Mapping[str, Any], sizes: Mapping[str, int]) -> dict[str, Any]:
    """``values`` with every parameter moved inside its :attr:`Param.at_most` / :attr:`Param.at_least`
    bounds, with a :class:`ParameterWarning` for each change.

    ``sizes`` holds the known sizes: ``"vertices"`` (the smaller shape's vertex count) and, once the
    initial map exists, ``"init_k"``.
    """
    import warnings

    out = dict(values)
    for p in spec.params:
        value = out.get(p.name)
        if p.type not in ("int", "float") or value is None or isinstance(value, bool):
            continue
        low, low_what = p.bound(p.at_least, out, sizes, lowest=False)
        high, high_what = p.bound(p.at_most, out, sizes, lowest=True)
        new = value
        if low is not None and new < low:
            new, why = type(value)(low), f"less than {low_what}"
        if high is not None and new > high:
            new, why = type(value)(high), f"more than {high_what}"
        if new != value:
            out[p.name] = new
            warnings.warn(f"{spec.name}: parameter '{p.name}' = {value} is {why}; using {new}",
                          ParameterWarning, stacklevel=2)
    return out


@dataclass(frozen=True)
class Needs:
    """What a plugin needs before it runs, declared from its parameter values.

    ``eigenpairs``: how many Laplace-Beltrami eigenpairs of each shape the plugin asks for, as the
    largest of the listed entries, each a parameter name (its value; None counts as 0) or a
    fixed int. A refiner that uses only the initial map's size lists nothing.

    ``plugins``: ``(parameter, kind)`` pairs: the value of the parameter names a plugin of that
    kind (e.g. an initialiser's ``descriptor``), which the plugin runs with its own parameters of
    the same names (:meth:`PluginSpec.shared_values`); that plugin's needs add to these.
    """

    eigenpairs: tuple[str | int, ...] = ()
    plugins: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class PluginSpec:
    """The declaration of one plugin: what it is, its parameters, what it needs and where its code lives."""

    kind: str
    name: str
    description: str
    target: str  # "package.module:callable", imported only by load()
    params: tuple[Param, ...] = ()
    label: str = ""
    source: str = field(default="", compare=False)  # the entry point that declared it
    needs: Needs = Needs()
    # Parameters the plugin no longer has, each with the value it now always uses and, as help, why:
    # saved sessions and scripts that set them to that value keep working.
    retired: tuple[Param, ...] = ()

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"plugin {self.name}: unknown kind {self.kind}")

    @property
    def is_builtin(self) -> bool:
        """True for the plugins corrkit itself declares (``corrkit_plugins`` entry points)."""
        return self.source.partition(" = ")[2].startswith("corrkit_plugins.")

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
        for key, value in self.without_retired(values).items():
            out[key] = self.param(key).coerce(value, plugin=self.name)
        return out

    def without_retired(self, values: Mapping[str, Any] | None) -> dict[str, Any]:
        """``values`` without the :attr:`retired` parameters, which must hold the value now always used.

        Raises :class:`ParameterError` for a retired parameter set to anything else.
        """
        retired = {p.name: p for p in self.retired}
        out = {}
        for key, value in (values or {}).items():
            old = retired.get(key)
            if old is None:
                out[key] = value
                continue
            try:
                same = old.coerce(value, plugin=self.name) == old.default
            except ParameterError:
                same = False
            if not same:
                raise ParameterError(f"{self.kind} '{self.name}' no longer has the parameter '{key}' (it always "
                                     f"uses {old.default!r}; got {value!r})", fix=old.help)
        return out

    def shared_values(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """This plugin's resolved parameters, taking the entries of ``values`` that it declares too.

        How a plugin that runs another one passes its parameters on: an initialiser's
        ``descriptor_k`` reaches a descriptor plugin that declares ``descriptor_k``; the
        descriptor's other parameters keep their defaults.
        """
        names = {p.name for p in self.params}
        return self.resolve({key: value for key, value in values.items() if key in names})

    def eigenpairs(self, values: Mapping[str, Any] | None = None, reg: Registry | None = None) -> int:
        """Eigenpairs of each shape this plugin needs with parameters ``values`` (see :class:`Needs`).

        Plugins named by a :attr:`Needs.plugins` parameter are looked up in ``reg`` (default: the
        process-wide registry).
        """
        vals = self.resolve(values)
        count = 0
        for entry in self.needs.eigenpairs:
            value = entry if isinstance(entry, int) else vals.get(entry)
            if isinstance(value, int) and not isinstance(value, bool):
                count = max(count, value)
        for param, kind in self.needs.plugins:
            if reg is None:
                from .registry import registry

                reg = registry()
            lookup = reg
            used = lookup.get(kind, vals[param])
            count = max(count, used.eigenpairs(used.shared_values(vals), lookup))
        return count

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


def _annotation_types(annotation: Any, namespace: Mapping[str, Any]) -> set[str] | None:
    """Names of the types an annotation allows (``"int | None"`` -> ``{"int", "None"}``); None: any."""
    import typing

    if annotation is inspect.Parameter.empty or annotation is Any:
        return None
    if isinstance(annotation, str):
        try:
            annotation = eval(annotation, dict(namespace))  # noqa: S307 - the plugin's own annotation
        except Exception:
            return {part.strip().removeprefix("builtins.") for part in annotation.split("|")}
    if annotation is None or annotation is type(None):
        return {"None"}
    args = typing.get_args(annotation)
    if args and typing.get_origin(annotation) in (typing.Union, types.UnionType):
        out: set[str] = set()
        for a in args:
            sub = _annotation_types(a, namespace)
            if sub is None:
                return None
            out |= sub
        return out
    if annotation is Any or annotation is object:
        return None
    return {getattr(annotation, "__name__", str(annotation))}


def _same_default(a: Any, b: Any) -> bool:
    """Equal values of the same kind (``True`` is not ``1``, ``30`` is not ``30.0``'s type)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    if isinstance(a, float) != isinstance(b, float) and a is not None and b is not None:
        return False
    return a == b


def check_signature(spec: PluginSpec) -> list[str]:
    """Disagreements between ``spec``'s declarations and its implementation's signature (empty: none).

    Imports the implementation. After the positional arguments of its kind (:data:`POSITIONAL`),
    every declared parameter must exist in the signature with the same default, and its
    annotation (or, without one, its default's type) must allow the declared type (``int``,
    ``float``, ``bool``, ``str`` for ``str`` and ``choice``; ``None`` too when ``optional``);
    every keyword parameter of the signature must be declared (a ``**kwargs`` target accepts
    declared names it does not list). Each declared default must also pass its own check
    (:meth:`Param.coerce`: range, choices, ``optional``). A plugin author can call this in a test.
    """
    where = f"{spec.kind} '{spec.name}'"
    problems: list[str] = []
    for p in spec.params:
        try:
            p.coerce(p.default, plugin=spec.name)
        except ParameterError as exc:
            problems.append(f"{where}: the declared default of '{p.name}' fails its own check ({exc})")
    try:
        fn = spec.load()
        sig = inspect.signature(fn)
    except (PluginError, TypeError, ValueError) as exc:
        return [*problems, f"{where}: cannot read the signature of {spec.target} ({exc})"]
    namespace = getattr(inspect.unwrap(fn), "__globals__", {})
    params = list(sig.parameters.values())
    n_pos = len(POSITIONAL[spec.kind])
    leading = [q for q in params[:n_pos] if q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD)]
    if len(leading) < n_pos:
        problems.append(f"{where}: {spec.target} must take the positional arguments "
                        f"({', '.join(POSITIONAL[spec.kind])}) first")
        return problems
    rest = {q.name: q for q in params[n_pos:] if q.kind not in (q.VAR_POSITIONAL, q.VAR_KEYWORD)}
    var_keyword = any(q.kind == q.VAR_KEYWORD for q in params)
    declared = {p.name for p in spec.params}
    for p in spec.params:
        q = rest.get(p.name)
        if q is None:
            if not var_keyword:
                problems.append(f"{where}: parameter '{p.name}' is declared but {spec.target} has no such argument")
            continue
        if q.default is inspect.Parameter.empty:
            problems.append(f"{where}: argument '{p.name}' of {spec.target} has no default "
                            f"(declared {p.default!r})")
        elif not _same_default(p.default, q.default):
            problems.append(f"{where}: parameter '{p.name}' is declared with default {p.default!r} but "
                            f"{spec.target} has {q.default!r}")
        allowed = _annotation_types(q.annotation, namespace)
        if q.annotation is inspect.Parameter.empty and q.default not in (None, inspect.Parameter.empty):
            allowed = {type(q.default).__name__}
        want = _TYPES[p.type].__name__
        if allowed is not None and want not in allowed:
            problems.append(f"{where}: parameter '{p.name}' is declared {p.type} but {spec.target} "
                            f"annotates it {' | '.join(sorted(allowed))}")
        if allowed is not None and p.optional and "None" not in allowed:
            problems.append(f"{where}: parameter '{p.name}' is declared optional but {spec.target} does "
                            "not accept None")
    for name in rest:
        if name not in declared:
            problems.append(f"{where}: argument '{name}' of {spec.target} is not declared")
    return problems
