"""Small file and text helpers shared by every room: ``WxH`` pairs, atomic writes and
JSON of numpy values.

One spelling of each, so that the command line, the study, the design and the
fabrication files agree on what they accept and never leave a half-written file.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from .errors import InputError

T = TypeVar("T", int, float)

#: Characters accepted between the two numbers of a pair ("9x6", "1920×1080").
PAIR_SEPARATORS = ("×", "*", ",")


def parse_pair(
    value: str | tuple | list, kind: Callable[[Any], T], message: str
) -> tuple[T, T]:
    """Two numbers from ``"WxH"`` (also ``W×H``, ``W*H``, ``W,H``) or a pair.

    Args:
        value (str | tuple | list): the text or a pair of numbers.
        kind (type): ``int`` or ``float``.
        message (str): the InputError message when it is not two numbers.

    Returns:
        tuple: (w, h) of ``kind``; ranges are the caller's to check.

    Raises:
        InputError: ``message``, if it is not exactly two numbers of ``kind``.
    """
    try:
        if isinstance(value, str):
            text = value.strip().lower()
            for sep in PAIR_SEPARATORS:
                text = text.replace(sep, "x")
            parts = text.split("x")
        else:
            parts = list(value)
        if len(parts) != 2:
            raise ValueError
        w, h = (kind(p) for p in parts)
    except (TypeError, ValueError):
        raise InputError(message) from None
    return w, h


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` for numpy arrays and scalars, paths and objects
    with a ``to_dict()``."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


#: errno -> what to do about it, for the one-line messages of failed writes.
_WRITE_HINTS = {
    errno.ENOSPC: "the disk is full: free some space or write elsewhere",
    getattr(errno, "EDQUOT", -1): "the disk quota is used up: free some space",
    errno.EFBIG: "the file is larger than this system allows: write elsewhere",
    errno.EROFS: "the file system is read-only: choose a writable folder",
    errno.EACCES: "permission denied: choose a folder you can write to",
    errno.EPERM: "permission denied: choose a folder you can write to",
    errno.EISDIR: "it is a folder: give a file name",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.ENOENT: "its folder does not exist",
    errno.ENAMETOOLONG: "the name is too long",
    errno.ELOOP: "too many symbolic links (a loop?)",
    errno.EPIPE: "the reader closed it",
    errno.EIO: "an input/output error of the device",
}


def describe_os_error(exc: OSError, path: str | os.PathLike | None = None) -> str:
    """``exc`` as a reason a user can act on: its ``strerror`` and, for the usual
    causes (disk full, read-only, a folder, ...), what to do."""
    why = exc.strerror or str(exc) or type(exc).__name__
    hint = _WRITE_HINTS.get(exc.errno)
    return f"{why} ({hint})" if hint else why


def write_error(path: str | os.PathLike, exc: OSError) -> InputError:
    """The :class:`InputError` of a write to ``path`` that failed with ``exc``."""
    return InputError(f"cannot write {path}: {describe_os_error(exc)}")


def check_output_path(path: str | os.PathLike, what: str = "output") -> Path:
    """Refuse an output path that cannot be a file before any work is done: a
    folder, a path whose folder is missing or not a folder, an empty name.

    Returns:
        Path: ``path``.

    Raises:
        InputError: why it cannot be written.
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise InputError(f"the {what} path is empty")
    p = Path(text)
    try:
        if p.is_dir():
            raise InputError(f"{what} {p} is a folder: give a file name")
        parent = p.parent
        if parent.exists() and not parent.is_dir():
            raise InputError(f"{what} {p}: {parent} is not a folder")
    except OSError as exc:
        raise InputError(f"{what} {p}: {describe_os_error(exc)}") from exc
    return p


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _is_special(path: Path) -> bool:
    """Whether ``path`` exists and is not a regular file or a folder (a device
    such as /dev/null or /dev/stdout, a FIFO): written in place, not replaced."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _made_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones created, deepest
    first (to remove again if the write fails)."""
    missing = []
    f = folder
    while not f.exists():
        missing.append(f)
        if f.parent == f:
            break
        f = f.parent
    for m in reversed(missing):
        m.mkdir()
    return missing


def write_files_atomic(items, *, make_parents: bool = False) -> list[Path]:
    """Write several files as one step, text or bytes: each goes to a temporary
    file in its folder first, and only when all are written are they renamed
    into place (each rename is atomic, so a reader never sees a torn file and
    concurrent writers of one path leave one whole file). A failure before the
    renames leaves every path as it was, removes the temporary files and the
    folders this call created. A path that is a symbolic link is written
    through the link; a device or FIFO (``/dev/null``, ``/dev/stdout``) is
    written in place, last. Files get the usual permissions (0666 less the
    umask), not mkstemp's 0600.

    Args:
        items (Iterable[tuple[str | PathLike, str | bytes]]): (path, content).
        make_parents (bool): create missing folders (removed again on failure).
            Defaults to False: a missing folder is an error.

    Raises:
        InputError: a path is a folder, its folder is missing, or a file cannot
            be written (disk full, read-only, ...): nothing is changed.
    """
    items = [(Path(p), c) for p, c in items]
    created: list[Path] = []
    staged: list[tuple[str, Path]] = []
    direct: list[tuple[Path, bytes]] = []
    current, done = None, False
    try:
        targets = []
        for path, content in items:
            current = path
            check_output_path(path)
            data = content.encode("utf-8") if isinstance(content, str) else content
            if path.is_symlink():
                path = Path(os.path.realpath(path))
            if _is_special(path):
                direct.append((path, bytes(data)))
                continue
            if not path.parent.is_dir():
                if not make_parents:
                    raise InputError(f"the folder of {path} does not exist")
                created += _made_parents(path.parent)
            targets.append((path, data))
        umask = _umask()
        for path, data in targets:
            current = path
            fd, tmp = tempfile.mkstemp(
                prefix=f".{path.name}.", suffix=".tmp", dir=path.parent
            )
            staged.append((tmp, path))
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, 0o666 & ~umask)
        for path, data in direct:
            current = path
            with open(path, "wb") as fh:
                fh.write(data)
        for tmp, path in staged:
            current = path
            os.replace(tmp, path)
        done = True
    except OSError as exc:
        raise write_error(current, exc) from exc
    finally:
        if not done:
            for tmp, _ in staged:
                Path(tmp).unlink(missing_ok=True)
            for folder in created:
                try:
                    folder.rmdir()
                except OSError:
                    pass
    return [p for p, _ in items]


def write_text_atomic(
    path: str | os.PathLike, text: str, *, make_parents: bool = True
) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a
    rename: a failed or interrupted run leaves no half-written file
    (:func:`write_files_atomic`).

    Raises:
        InputError: the folder does not exist and ``make_parents`` is False, or
            the file cannot be written.
    """
    return write_files_atomic([(path, text)], make_parents=make_parents)[0]


def write_bytes_atomic(
    path: str | os.PathLike, data: bytes, *, make_parents: bool = True
) -> Path:
    """:func:`write_text_atomic` of bytes (an encoded image, a PDF)."""
    return write_files_atomic([(path, data)], make_parents=make_parents)[0]


def write_texts_atomic(items) -> list[Path]:
    """Write several files as one step (:func:`write_files_atomic`): every text
    goes to a temporary file in its folder first, and only when all are written
    are they renamed into place.

    Args:
        items (Iterable[tuple[str | PathLike, str]]): (path, text) pairs; the
            folders must exist.

    Raises:
        InputError: a folder does not exist or a file cannot be written (the
            temporary files are removed).
    """
    return write_files_atomic(items)


def write_json_atomic(
    path: str | os.PathLike,
    obj: Any,
    *,
    indent: int = 1,
    make_parents: bool = True,
    trailing_newline: bool = True,
) -> Path:
    """:func:`write_text_atomic` of ``obj`` as JSON (numpy values allowed)."""
    text = json.dumps(obj, indent=indent, default=json_default)
    return write_text_atomic(
        path, text + ("\n" if trailing_newline else ""), make_parents=make_parents
    )


#: The most digits an integer in a file focalgrid reads may have: real files hold
#: image sizes and counts (at most 7 digits); Python refuses 4300 and more, and
#: converting long ones costs quadratic time.
MAX_INT_DIGITS = 20


def not_a_file(path: str | os.PathLike, noun: str) -> InputError:
    """The error for an input path that is not a readable file (``noun``: "image
    file", "video", ...): a folder, a broken symbolic link or a loop of them, or
    nothing at all."""
    p = Path(path)
    try:
        if p.is_dir():
            return InputError(f"the {noun} {p} is a folder, not a file")
        if p.is_symlink():
            return InputError(
                f"the {noun} {p} is a symbolic link to nothing (broken, or a loop)"
            )
        if p.exists():
            return InputError(f"the {noun} {p} is not a regular file")
    except OSError as exc:  # a name too long for the system
        return InputError(f"the {noun} {p}: {describe_os_error(exc)}")
    return InputError(f"no such {noun}: {p}")


def is_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a regular file (False, not an error, for a name the
    system refuses, e.g. too long)."""
    try:
        return Path(path).is_file()
    except (OSError, ValueError):
        return False


def read_text_capped(
    path: str | os.PathLike, what: str, max_bytes: int, *, errors: str = "strict"
) -> str:
    """The UTF-8 text of a small input file (a camera file, a design), refused
    before reading when it is larger than ``max_bytes``; ``errors`` as for
    ``bytes.decode`` ("replace": a stray Latin-1 comment is not an error).

    Raises:
        InputError: missing, a folder, unreadable, too large, not UTF-8 text or
            holding NUL bytes.
    """
    p = Path(path)
    try:
        if not p.is_file():
            raise not_a_file(p, what)
        size = p.stat().st_size
        if size > max_bytes:
            raise InputError(
                f"{what} {p} is {size} bytes; at most {max_bytes} are read "
                f"(real ones are far smaller: is it the right file?)"
            )
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"cannot read {what} {p}: {describe_os_error(exc)}") from exc
    if len(data) > max_bytes:
        raise InputError(f"{what} {p} is more than {max_bytes} bytes")
    if b"\0" in data:
        raise InputError(f"{what} {p} is not a text file (it holds NUL bytes)")
    try:
        return data.decode("utf-8-sig", errors=errors)
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {p} is not UTF-8 text ({exc.reason})") from exc


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def bracket_depth(text: str) -> int:
    """How deep ``[ ]`` and ``{ }`` nest in ``text`` (quoted strings skipped):
    checked before parsing, so that a file nested 200000 deep is refused
    without recursing."""
    import numpy as np

    bare = _JSON_STRING.sub("", text).encode("utf-8", "replace")
    b = np.frombuffer(bare, dtype=np.uint8)
    step = np.zeros(b.shape, np.int32)
    step[(b == ord("[")) | (b == ord("{"))] = 1
    step[(b == ord("]")) | (b == ord("}"))] = -1
    return int(np.cumsum(step).max(initial=0))


def loads_json_capped(text: str, what: str, *, max_depth: int) -> Any:
    """``json.loads`` of an input file's text with its nesting and its integers
    bounded (:func:`bracket_depth`, :data:`MAX_INT_DIGITS`); NaN and Infinity
    parse as floats, for the caller's field checks to refuse where they matter.

    Raises:
        InputError: not JSON, nested deeper than ``max_depth``, or an integer
            longer than :data:`MAX_INT_DIGITS` digits.
    """
    depth = bracket_depth(text)
    if depth > max_depth:
        raise InputError(
            f"{what} nests {depth} levels deep; at most {max_depth} are read"
        )

    def parse_int(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_INT_DIGITS:
            raise InputError(
                f"{what} holds an integer of {len(digits.lstrip('-'))} digits; at "
                f"most {MAX_INT_DIGITS} are read"
            )
        return int(digits)

    try:
        return json.loads(text, parse_int=parse_int)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{what} is not valid JSON ({exc.msg}, line {exc.lineno} column "
            f"{exc.colno})"
        ) from exc
    except RecursionError as exc:  # (bracket_depth bounds it; a last guard)
        raise InputError(f"{what} nests too deep") from exc


def read_json(path: str | os.PathLike) -> Any | None:
    """The JSON in ``path``, or None if it is missing or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
