"""Reading JSON files corrkit wrote earlier (sessions, autosaves) and checking every field.

A file read back may be damaged, edited by hand or written by something else: each field is
checked for its type and range here, and a problem becomes one :class:`~corrkit.errors.CorrkitError`
line naming the file and the field (``"landmarks.pairs[3] has 3 numbers, expected 2"``), never
a ``TypeError`` deep inside the program. Integers must be JSON integers (``1.0`` is not an index),
numbers must be finite, and nesting deeper than Python's recursion limit is refused.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from .errors import CorrkitError

#: Indices above this cannot be vertex indices (and would overflow int64 arithmetic).
MAX_INDEX = 2**62


def type_name(value: Any) -> str:
    """A JSON value's type in words: ``"a string"``, ``"a list"``, ``"null"``, ..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


class JsonReader:
    """Checks fields of one JSON document; every failure raises ``error`` naming ``path``."""

    def __init__(self, path: str | os.PathLike | None, error: type[CorrkitError] = CorrkitError,
                 fix: str = "The file is damaged; write it again."):
        self.path, self.error, self.fix = path, error, fix

    def fail(self, problem: str) -> CorrkitError:
        """The error to raise for ``problem``."""
        return self.error(problem, path=self.path, fix=self.fix)

    def parse(self, data: bytes | str) -> Any:
        """The document, or an error for text that is not JSON (incl. deep nesting and huge integers)."""
        try:
            text = data.decode("utf-8-sig") if isinstance(data, bytes) else data
        except UnicodeDecodeError:
            raise self.fail("is not UTF-8 text, so not a JSON file") from None
        try:
            return json.loads(text)
        except RecursionError:
            raise self.fail("is nested too deeply to be read (not a file corrkit wrote)") from None
        except json.JSONDecodeError as exc:
            raise self.fail(f"is not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
        except ValueError as exc:  # e.g. an integer of more than 4300 digits
            raise self.fail(f"holds a value that cannot be read ({str(exc)[:80]})") from None

    def obj(self, value: Any, what: str, optional: bool = False) -> dict | None:
        """``value`` as a JSON object (``None`` allowed with ``optional``)."""
        if value is None and optional:
            return None
        if not isinstance(value, dict):
            raise self.fail(f"{what} is {type_name(value)}, not an object")
        return value

    def sequence(self, value: Any, what: str) -> list:
        """``value`` as a JSON list."""
        if not isinstance(value, list):
            raise self.fail(f"{what} is {type_name(value)}, not a list")
        return value

    def string(self, value: Any, what: str, optional: bool = False) -> str | None:
        """``value`` as a string."""
        if value is None and optional:
            return None
        if not isinstance(value, str):
            raise self.fail(f"{what} is {type_name(value)}, not a string")
        return value

    def boolean(self, value: Any, what: str) -> bool:
        """``value`` as a boolean."""
        if not isinstance(value, bool):
            raise self.fail(f"{what} is {type_name(value)}, not true or false")
        return value

    def integer(self, value: Any, what: str, low: int | None = None, high: int | None = None) -> int:
        """``value`` as an integer in ``[low, high]`` (a float is refused, even ``1.0``)."""
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{what} is {type_name(value)}, not an integer")
        if (low is not None and value < low) or (high is not None and value > high):
            shown = str(value) if abs(value) < 10**20 else f"an integer of {len(str(abs(value)))} digits"
            raise self.fail(f"{what} is {shown}, outside [{low}, {high}]")
        return value

    def number(self, value: Any, what: str) -> float:
        """``value`` as a finite number."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(f"{what} is {type_name(value)}, not a number")
        try:
            out = float(value)
        except OverflowError:
            raise self.fail(f"{what} is too large") from None
        if not math.isfinite(out):
            raise self.fail(f"{what} is {out}, not a finite number")
        return out

    def scalar(self, value: Any, what: str) -> Any:
        """A JSON scalar (null, boolean, integer, finite number or string)."""
        if value is None or isinstance(value, (bool, str)):
            return value
        if isinstance(value, int):
            return self.integer(value, what, -MAX_INDEX, MAX_INDEX)
        if isinstance(value, float):
            return self.number(value, what)
        raise self.fail(f"{what} is {type_name(value)}, not a single value")

    def scalars(self, value: Any, what: str) -> dict[str, Any]:
        """An object of scalars, e.g. plugin parameters."""
        obj = self.obj(value, what)
        return {str(k): self.scalar(v, f"{what}.{k}") for k, v in obj.items()}

    def indices(self, value: Any, what: str, width: int | None = None) -> np.ndarray:
        """A list of integer indices (``width`` None) or of rows of ``width`` integers, as int64.

        Each entry must be a JSON integer with ``|i| < 2**62``; rows must have exactly ``width``.
        """
        if not isinstance(value, list):
            raise self.fail(f"{what} is {type_name(value)}, not a list")
        if width is None:
            flat = value
        else:
            for i, row in enumerate(value):
                if not isinstance(row, list):
                    raise self.fail(f"{what}[{i}] is {type_name(row)}, not a list of {width} integers")
                if len(row) != width:
                    raise self.fail(f"{what}[{i}] has {len(row)} numbers, expected {width}")
            flat = [x for row in value for x in row]
        if not all(type(x) is int for x in flat):
            bad = next(i for i, x in enumerate(flat) if type(x) is not int)
            row = f"[{bad // width}]" if width else f"[{bad}]"
            raise self.fail(f"{what}{row} holds {type_name(flat[bad])} where an integer index belongs")
        if flat and max(max(flat), -min(flat)) >= MAX_INDEX:
            raise self.fail(f"{what} holds an integer too large to be an index")
        arr = np.array(flat, dtype=np.int64)
        return arr if width is None else arr.reshape(-1, width)

    def matrix(self, value: Any, what: str, shape: tuple[int, int]) -> np.ndarray:
        """A list of ``shape[0]`` rows of ``shape[1]`` finite numbers."""
        if not isinstance(value, list) or len(value) != shape[0]:
            raise self.fail(f"{what} is not a list of {shape[0]} rows")
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != shape[1]:
                raise self.fail(f"{what}[{i}] is not a row of {shape[1]} numbers")
            for x in row:
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise self.fail(f"{what}[{i}] holds {type_name(x)}, not a number")
        try:
            arr = np.array(value, dtype=np.float64)
        except OverflowError:
            raise self.fail(f"{what} holds a number too large") from None
        if not np.isfinite(arr).all():
            raise self.fail(f"{what} holds NaN or infinite values")
        return arr
