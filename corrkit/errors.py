"""Exception types of corrkit.

Every error a user can cause (a bad file, a bad landmark list, a bad parameter) is raised as a
subclass of :class:`CorrkitError` whose message says *what* is wrong, *where* (the file), and *what
to do*. The CLI prints that message as one line; the app shows it in a dialog.
"""

from __future__ import annotations

import os


class CorrkitError(Exception):
    """Base class for every user-facing corrkit error."""

    def __init__(self, problem: str, *, path: str | os.PathLike | None = None, fix: str = ""):
        self.path = os.fspath(path) if path is not None else None
        self.problem = problem
        self.fix = fix
        super().__init__(self._compose())

    def _compose(self) -> str:
        where = f"{self.path}: " if self.path else ""
        problem = self.problem if self.problem.endswith((".", "!", "?")) else f"{self.problem}."
        fix = f" {self.fix}" if self.fix else ""
        return f"{where}{problem}{fix}"


class ShapeError(CorrkitError):
    """A mesh file cannot be turned into a usable shape."""


class LandmarkError(CorrkitError):
    """A landmark file or landmark list is invalid."""


class MapError(CorrkitError):
    """A correspondence/map file or array is invalid."""


class DegenerateMapError(CorrkitError):
    """A computed map is unusable: non-finite or zero, or collapsed onto a few source vertices."""


class DescriptorError(CorrkitError):
    """A per-vertex descriptor file or array is invalid."""


class ParameterError(CorrkitError):
    """A plugin parameter has a wrong name, type or value."""


class PluginError(CorrkitError):
    """A plugin cannot be found or loaded."""


class CancelledError(CorrkitError):
    """Work was cancelled by the user."""

    def __init__(self, problem: str = "cancelled by the user"):
        super().__init__(problem)


class ShapeWarning(UserWarning):
    """A mesh is usable but suspicious (several components, non-manifold edges, ...)."""


class Terminated(KeyboardInterrupt):
    """Raised in the main thread by SIGTERM, so that it unwinds like Ctrl-C (outputs untouched).

    It lives here, not in :mod:`corrkit.cli`, so that ``python -m corrkit.cli`` (where that module is
    ``__main__``) and the commands that raise it share one class: the exit status (143) depends on it.
    """
