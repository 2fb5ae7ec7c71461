"""Atomic file writes: write beside the target, flush, fsync, then rename into place."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_open", "atomic_write_bytes", "atomic_write_text"]


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path``.

    A crash or an exception inside the block leaves ``path`` as it was (the previous good
    file, or absent) and removes the temporary file.  The file is flushed and fsynced before
    the rename, and gets the permissions the umask gives a new file.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; its folder is made if missing.
    mode : str
        ``"wb"`` (bytes) or ``"w"`` (UTF-8 text, ``"\\n"`` line ends).

    Yields
    ------
    file object
        The temporary file, open for writing.

    Raises
    ------
    ValueError
        For any other mode (it only writes).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes only: mode 'w' or 'wb', got {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": "\n"})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to a file atomically (see :func:`atomic_open`).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; its folder is made if missing.
    data : bytes
        Its whole content.
    """
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write text (UTF-8) to a file atomically (see :func:`atomic_open`).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; its folder is made if missing.
    text : str
        Its whole content.
    """
    with atomic_open(path, "w") as fh:
        fh.write(text)
