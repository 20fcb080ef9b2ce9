"""Files the toolkit writes: each to a temporary name beside it, flushed and renamed over the
target, so that a reader (or a run after a kill) sees the old file or the whole new one, never a
part; and a failed write as one line naming the path and what to do (:class:`StorageError`)."""

from __future__ import annotations

import contextlib
import errno
import os
import uuid
from pathlib import Path

from slflc.core.errors import InputError

#: what the user can do about an OSError, by errno
_REMEDY = {
    errno.ENOSPC: ("no space left on the device", "free some space or choose another folder, and rerun"),
    errno.EDQUOT: ("disk quota exceeded", "free some space or choose another folder, and rerun"),
    errno.EACCES: ("permission denied", "make it writable or choose another folder, and rerun"),
    errno.EPERM: ("operation not permitted", "make it writable or choose another folder, and rerun"),
    errno.EROFS: ("read-only file system", "choose a writable folder and rerun"),
}
TEMPORARY_MARK = ".tmp-"  # in every temporary name: `.NAME.tmp-XXXXXXXX`


class StorageError(InputError):
    """A file that could not be written or read back: what the user must fix (a full disk, a
    read-only folder), never a flight's outcome. One line: ``PATH: what happened; what to do``."""

    def __init__(self, path, reason: str, remedy: str):
        self.path, self.reason, self.remedy = str(path), reason, remedy
        super().__init__(f"{path}: {reason}; {remedy}")

    def __reduce__(self):  # across processes (a Dask worker's) with its three parts
        return StorageError, (self.path, self.reason, self.remedy)


def _errno_of(exc: BaseException) -> int | None:
    if getattr(exc, "errno", None):
        return exc.errno
    text = str(exc)  # Arrow's OSError carries the errno in its message only
    for number, (_, _) in _REMEDY.items():
        if os.strerror(number) in text or f"errno {number}" in text.lower():
            return number
    return None


def storage_error(exc: BaseException, path, then: str = "") -> StorageError:
    """The :class:`StorageError` for ``exc`` (an OSError) writing ``path``; ``then`` is said
    after the remedy (what is kept, what runs again)."""
    if isinstance(exc, StorageError):
        return StorageError(exc.path, exc.reason, exc.remedy + then)
    number = _errno_of(exc)
    reason, remedy = _REMEDY.get(number, (
        f"cannot write ({getattr(exc, 'strerror', None) or ' '.join(str(exc).split())[:160]})",
        "check the folder and rerun"))
    return StorageError(path, reason, remedy + then)


def temporary_name(path: Path) -> Path:
    """A hidden name beside ``path`` that no reader's ``*.parquet`` or ``*.png`` matches:
    ``.NAME.tmp-XXXXXXXX``."""
    return path.with_name(f".{path.name}{TEMPORARY_MARK}{uuid.uuid4().hex[:8]}")


@contextlib.contextmanager
def replacing(path):
    """Write ``path`` whole or not at all: yields a temporary path beside it to write; on leaving
    the block that file is flushed to disk and renamed over ``path``; on an error it is removed
    and an OSError becomes a :class:`StorageError` naming ``path``.

    Examples
    --------
    >>> with replacing(out / "flight.parquet") as tmp:   # doctest: +SKIP
    ...     frame.to_parquet(tmp, index=False)
    """
    path = Path(path)
    tmp = temporary_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise storage_error(exc, path) from None
        raise


def write_text(path, text: str) -> Path:
    """``path`` holds ``text`` (UTF-8), written by :func:`replacing`."""
    with replacing(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path, data: bytes) -> Path:
    """``path`` holds ``data``, written by :func:`replacing`."""
    with replacing(path) as tmp:
        Path(tmp).write_bytes(data)
    return Path(path)


def save_figure(fig, path, **kwargs) -> Path:
    """``fig.savefig(path, **kwargs)`` by :func:`replacing` (the format from ``path``'s suffix)."""
    kwargs.setdefault("format", Path(path).suffix.lstrip(".") or None)
    with replacing(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return Path(path)


def remove_temporaries(folder) -> int:
    """Remove what killed writers left under ``folder`` (temporary names of :func:`replacing`
    and the campaign's older ``.part-*.tmp``); only safe while no writer runs there. Returns how
    many."""
    removed = 0
    for leftover in Path(folder).rglob(".*"):
        if leftover.is_file() and (TEMPORARY_MARK in leftover.name or leftover.name.endswith(".tmp")):
            with contextlib.suppress(OSError):
                leftover.unlink()
                removed += 1
    return removed
