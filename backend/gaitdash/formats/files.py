"""What the format readers and writers are given: a path or an open file object.

A *source* is a path (``str`` or ``os.PathLike``) or a file object opened for reading, in
binary or text mode (text is encoded as UTF-8). A *target* is a path or a file object
opened for writing, binary or text. Error messages name a file object by its ``name``
attribute's last part (an ``open()``-ed file), else by the ``name`` the caller gives.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import IO

from ..core.errors import RecordingError

__all__ = ["Source", "Target", "read_bytes", "source_name", "write_to"]

Source = str | os.PathLike[str] | IO[bytes] | IO[str]
Target = str | os.PathLike[str] | IO[bytes] | IO[str]


def source_name(source: Source | Target, name: str | None = None) -> str:
    """The file name messages use: ``name`` when given, else the last part of the path (or
    of the file object's ``name``), else ``"the file"``."""
    if name is not None:
        return name
    if isinstance(source, (str, os.PathLike)):
        return Path(source).name
    own = getattr(source, "name", None)
    return Path(own).name if isinstance(own, (str, os.PathLike)) and str(own) else "the file"


def read_bytes(source: Source, what: str = "a recording file") -> bytes:
    """The bytes of a path or file object, or a :class:`RecordingError` in words (``what``
    names the file kind)."""
    if not isinstance(source, (str, os.PathLike)):
        try:
            data = source.read()
        except OSError as exc:
            raise RecordingError(
                f"cannot read {source_name(source)}: {exc.strerror or exc}"
            ) from None
        return data.encode("utf-8") if isinstance(data, str) else bytes(data)
    path = Path(source)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise RecordingError(f"file not found: {path}") from None
    except IsADirectoryError:
        raise RecordingError(f"{path} is a folder, not {what}") from None
    except PermissionError:
        raise RecordingError(f"cannot read {path}: permission denied") from None
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from None


class _TextSink:
    """Takes UTF-8 bytes of whole cells and writes them to a text stream."""

    def __init__(self, stream: IO[str]):
        self._stream = stream

    def write(self, data: bytes) -> int:
        return self._stream.write(data.decode("utf-8"))


def write_to(target: IO[bytes] | IO[str]) -> IO[bytes] | _TextSink:
    """A ``write(bytes)`` object for a file object: itself when binary, else a UTF-8 decoder
    in front of the text stream (the bytes written must be whole UTF-8 characters)."""
    if isinstance(target, io.TextIOBase):
        return _TextSink(target)
    return target  # type: ignore[return-value]
