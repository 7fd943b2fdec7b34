"""Undo and redo as an ordinary command stack (plain Python, no Qt).

A :class:`Command` knows how to apply itself (``redo``) and how to take itself back (``undo``).
:class:`CommandStack` keeps the history: pushing a command applies it and drops whatever had been
undone; ``undo``/``redo`` walk the history. :class:`MacroCommand` groups commands that undo as one
step, and :meth:`CommandStack.attach` adds a follow-up to the last command (or to a given applied
one), so that an edit and the result it causes (a landmark edit and the map re-matched from it)
come back together.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from psygnal import Signal


class Command:
    """One undoable change. Subclasses implement :meth:`redo` and :meth:`undo`."""

    def __init__(self, text: str):
        self.text = text

    def redo(self) -> None:
        """Apply the change."""
        raise NotImplementedError

    def undo(self) -> None:
        """Take the change back."""
        raise NotImplementedError


class CallCommand(Command):
    """A command made of two callables: ``do()`` applies, ``undo()`` takes back."""

    def __init__(self, text: str, do: Callable[[], None], undo: Callable[[], None]):
        super().__init__(text)
        self._do, self._undo = do, undo

    def redo(self) -> None:
        self._do()

    def undo(self) -> None:
        self._undo()


class MacroCommand(Command):
    """Several commands that undo and redo as one (undone in reverse order)."""

    def __init__(self, text: str, commands: Sequence[Command] = ()):
        super().__init__(text)
        self.commands = list(commands)

    def redo(self) -> None:
        for c in self.commands:
            c.redo()

    def undo(self) -> None:
        for c in reversed(self.commands):
            c.undo()


class CommandStack:
    """The undo history of one session.

    ``changed`` fires after every push, undo, redo, attach and clear (menus update their text and
    enabled state from it); ``applied`` fires after a push, an undo or a redo with ``"push"``,
    ``"undo"`` or ``"redo"`` (what reacts to the user's edits listens to it). ``index`` is the
    number of applied commands.
    """

    changed = Signal()
    applied = Signal(str)

    def __init__(self) -> None:
        self._commands: list[Command] = []
        self._index = 0
        self._busy = False

    # --- queries ------------------------------------------------------------------------------------
    @property
    def index(self) -> int:
        """How many commands are applied (the rest can be redone)."""
        return self._index

    def count(self) -> int:
        """Number of commands in the history."""
        return len(self._commands)

    def text(self, i: int) -> str:
        """Text of command ``i`` (0 = oldest)."""
        return self._commands[i].text

    def can_undo(self) -> bool:
        """True when there is a command to undo."""
        return self._index > 0

    def can_redo(self) -> bool:
        """True when there is an undone command to redo."""
        return self._index < len(self._commands)

    def undo_text(self) -> str:
        """Text of the command :meth:`undo` would take back ("" when none)."""
        return self._commands[self._index - 1].text if self.can_undo() else ""

    def redo_text(self) -> str:
        """Text of the command :meth:`redo` would apply ("" when none)."""
        return self._commands[self._index].text if self.can_redo() else ""

    @property
    def top(self) -> Command | None:
        """The newest applied command (None when nothing is applied)."""
        return self._commands[self._index - 1] if self._index else None

    def is_applied(self, command: Command | None) -> bool:
        """True when ``command`` (or the macro it was wrapped into) is in the applied part of the history."""
        return command is not None and self._find(command) is not None

    def _find(self, command: Command) -> int | None:
        for i in range(self._index):
            c = self._commands[i]
            if c is command or (isinstance(c, MacroCommand) and c.commands and c.commands[0] is command):
                return i
        return None

    @property
    def applying(self) -> bool:
        """True while a command is being applied or taken back (observers may skip side effects)."""
        return self._busy

    # --- changes ------------------------------------------------------------------------------------
    def push(self, command: Command) -> None:
        """Apply ``command`` and make it the newest step (undone steps are dropped)."""
        self._run(command.redo)
        del self._commands[self._index :]
        self._commands.append(command)
        self._index += 1
        self.changed.emit()
        self.applied.emit("push")

    def attach(self, command: Command, to: Command | None = None) -> None:
        """Apply ``command`` as part of step ``to`` (default: the newest), so that one undo takes both back.

        ``to`` must be applied (:meth:`is_applied`); the steps after it stay as they are. With
        nothing to attach to (empty history, the newest step undone, or ``to`` not applied) it is
        pushed.
        """
        if to is None:
            at = self._index - 1 if self._index and self._index == len(self._commands) else None
        else:
            at = self._find(to)
        if at is None:
            self.push(command)
            return
        self._run(command.redo)
        step = self._commands[at]
        if not isinstance(step, MacroCommand) or step is to:
            step = MacroCommand(step.text, [step])
            self._commands[at] = step
        step.commands.append(command)
        self.changed.emit()

    def undo(self) -> None:
        """Take the newest applied command back."""
        if self.can_undo():
            self._index -= 1
            self._run(self._commands[self._index].undo)
            self.changed.emit()
            self.applied.emit("undo")

    def redo(self) -> None:
        """Apply the oldest undone command again."""
        if self.can_redo():
            self._run(self._commands[self._index].redo)
            self._index += 1
            self.changed.emit()
            self.applied.emit("redo")

    def clear(self) -> None:
        """Forget the history (the current state stays)."""
        self._commands.clear()
        self._index = 0
        self.changed.emit()

    def _run(self, fn: Callable[[], None]) -> None:
        self._busy = True
        try:
            fn()
        finally:
            self._busy = False
