"""Edits as command objects on an undo stack (plain Python, testable without a GUI)."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from scanrig.session import Change, RigSession

__all__ = ["Command", "SetLandmarks", "UndoStack"]


class Command(Protocol):
    """What the undo stack holds: an edit that can be applied, reverted and merged."""

    def apply(self, session: "RigSession") -> "Change":
        """Make the edit.

        Parameters
        ----------
        session : RigSession
            The session to edit.

        Returns
        -------
        Change
            What the edit did.
        """
        ...

    def revert(self, session: "RigSession") -> "Change":
        """Undo the edit.

        Parameters
        ----------
        session : RigSession
            The session it was applied to.

        Returns
        -------
        Change
            What undoing it did.
        """
        ...

    def merged_with(self, later: object) -> "Command | None":
        """This edit and a later one as one undo step, if they merge.

        Parameters
        ----------
        later : object
            The command pushed after this one.

        Returns
        -------
        Command or None
            One command doing both, or None when they stay two steps.
        """
        ...


@dataclass(frozen=True)
class SetLandmarks:
    """Set some landmarks; consecutive sets in one drag merge into one undo step.

    Parameters
    ----------
    old, new : tuple of (str, Landmark or None)
        (name, landmark) pairs before and after, None for a landmark not placed (undoing the
        placing of a missing landmark reverts it to None).
    drag_id : int, optional
        The drag this edit belongs to (:meth:`RigSession.new_drag_id`); None for an edit
        that never merges.
    label : str
        What the edit is called in the Undo menu (``"move left_knee"``).
    """
    old: tuple
    new: tuple
    drag_id: int | None = None
    label: str = "move landmark"

    def apply(self, session: "RigSession") -> "Change":
        """Set the new landmarks (:meth:`RigSession.apply_landmarks`).

        Parameters
        ----------
        session : RigSession
            The session to edit.

        Returns
        -------
        Change
            What the edit recomputed.
        """
        return session.apply_landmarks(dict(self.new))

    def revert(self, session: "RigSession") -> "Change":
        """Set the old landmarks back.

        Parameters
        ----------
        session : RigSession
            The session it was applied to.

        Returns
        -------
        Change
            What undoing it recomputed.
        """
        return session.apply_landmarks(dict(self.old))

    def merged_with(self, later: object) -> "SetLandmarks | None":
        """This set and a later one of the same drag as one undo step.

        Parameters
        ----------
        later : object
            The command pushed after this one.

        Returns
        -------
        SetLandmarks or None
            This command with ``later``'s new positions when ``later`` is a SetLandmarks of
            the same drag (``drag_id`` not None) setting the same landmarks; else None.
        """
        same_drag = (isinstance(later, SetLandmarks) and self.drag_id is not None
                     and later.drag_id == self.drag_id
                     and [n for n, _ in later.new] == [n for n, _ in self.new])
        return replace(self, new=later.new) if same_drag else None


class UndoStack:
    """A linear undo history; pushing after an undo drops the redo branch."""

    def __init__(self) -> None:
        self._done: list[Command] = []
        self._undone: list[Command] = []

    def push(self, command: Command) -> None:
        """Add a command that has been applied; it merges into the last one if it can.

        Parameters
        ----------
        command : Command
            The command; the redo branch is dropped.
        """
        if self._done:
            merged = self._done[-1].merged_with(command)
            if merged is not None:
                self._done[-1] = merged
                self._undone.clear()
                return
        self._done.append(command)
        self._undone.clear()

    def pop_undo(self) -> Command | None:
        """Move the last command done to the redo side.

        Returns
        -------
        Command or None
            The command to revert, None when there is none.
        """
        if not self._done:
            return None
        c = self._done.pop()
        self._undone.append(c)
        return c

    def pop_redo(self) -> Command | None:
        """Move the last command undone back to the done side.

        Returns
        -------
        Command or None
            The command to apply again, None when there is none.
        """
        if not self._undone:
            return None
        c = self._undone.pop()
        self._done.append(c)
        return c

    def restore_undo(self, command: Command) -> None:
        """Put back a command whose revert failed (undo :meth:`pop_undo`).

        Parameters
        ----------
        command : Command
            The command :meth:`pop_undo` returned.
        """
        self._undone.remove(command)
        self._done.append(command)

    def restore_redo(self, command: Command) -> None:
        """Put back a command whose apply failed (undo :meth:`pop_redo`).

        Parameters
        ----------
        command : Command
            The command :meth:`pop_redo` returned.
        """
        self._done.remove(command)
        self._undone.append(command)

    @property
    def next_undo(self) -> Command | None:
        """The command undo would revert (None when there is none)."""
        return self._done[-1] if self._done else None

    @property
    def next_redo(self) -> Command | None:
        """The command redo would apply again (None when there is none)."""
        return self._undone[-1] if self._undone else None

    @property
    def top(self) -> Command | None:
        """The last command done (None at the start): marks a saved state."""
        return self._done[-1] if self._done else None

    @property
    def can_undo(self) -> bool:
        """Whether there is a command to undo."""
        return bool(self._done)

    @property
    def can_redo(self) -> bool:
        """Whether there is a command to redo."""
        return bool(self._undone)

    def __len__(self) -> int:
        return len(self._done)
