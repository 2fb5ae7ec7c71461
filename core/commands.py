"""Edits as command objects on an undo stack (plain Python, testable without a GUI)."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from scanrig.session import Change, RigSession


class Command(Protocol):
    def apply(self, session: "RigSession") -> "Change": ...
    def revert(self, session: "RigSession") -> "Change": ...
    def merged_with(self, later: object) -> "Command | None": ...


@dataclass(frozen=True)
class SetLandmarks:
    """Set some landmarks; consecutive sets in one drag merge into one undo step.

    old, new : tuples of (name, Landmark or None) pairs, None for a landmark not placed
               (placing a missing landmark reverts to None); drag_id : the drag this belongs
               to; label : what the edit is called in the Undo menu ("move left_knee").
    """
    old: tuple
    new: tuple
    drag_id: int | None = None
    label: str = "move landmark"

    def apply(self, session: "RigSession") -> "Change":
        return session.apply_landmarks(dict(self.new))

    def revert(self, session: "RigSession") -> "Change":
        return session.apply_landmarks(dict(self.old))

    def merged_with(self, later: object) -> "SetLandmarks | None":
        same_drag = (isinstance(later, SetLandmarks) and self.drag_id is not None
                     and later.drag_id == self.drag_id
                     and [n for n, _ in later.new] == [n for n, _ in self.new])
        return replace(self, new=later.new) if same_drag else None


class UndoStack:
    """A linear undo history; pushing after an undo drops the redo branch."""

    def __init__(self) -> None:
        self._done: list = []
        self._undone: list = []

    def push(self, command) -> None:
        if self._done:
            merged = self._done[-1].merged_with(command)
            if merged is not None:
                self._done[-1] = merged
                self._undone.clear()
                return
        self._done.append(command)
        self._undone.clear()

    def pop_undo(self):
        if not self._done:
            return None
        c = self._done.pop()
        self._undone.append(c)
        return c

    def pop_redo(self):
        if not self._undone:
            return None
        c = self._undone.pop()
        self._done.append(c)
        return c

    def restore_undo(self, command) -> None:
        """Put back a command whose revert failed."""
        self._undone.remove(command)
        self._done.append(command)

    def restore_redo(self, command) -> None:
        self._done.remove(command)
        self._undone.append(command)

    @property
    def next_undo(self):
        """The command undo would revert (None when there is none)."""
        return self._done[-1] if self._done else None

    @property
    def next_redo(self):
        """The command redo would apply again (None when there is none)."""
        return self._undone[-1] if self._undone else None

    @property
    def top(self):
        """The last command done (None at the start): marks a saved state."""
        return self._done[-1] if self._done else None

    @property
    def can_undo(self) -> bool:
        return bool(self._done)

    @property
    def can_redo(self) -> bool:
        return bool(self._undone)

    def __len__(self) -> int:
        return len(self._done)
