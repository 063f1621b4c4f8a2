"""Small file and text helpers shared by every room: ``WxH`` pairs, atomic writes and
JSON of numpy values.

One spelling of each, so that the command line, the study, the design and the
fabrication files agree on what they accept and never leave a half-written file.
"""

from __future__ import annotations

import json
import os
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


def write_text_atomic(
    path: str | os.PathLike, text: str, *, make_parents: bool = True
) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a
    rename: a failed or interrupted run leaves no half-written file. The file gets
    the usual permissions (0666 less the umask), not mkstemp's 0600.

    Raises:
        InputError: the folder does not exist and ``make_parents`` is False.
    """
    path = Path(path)
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    elif not path.parent.is_dir():
        raise InputError(f"the folder of {path} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_texts_atomic(items) -> list[Path]:
    """Write several files as one step: every text goes to a temporary file in its
    folder first, and only when all are written are they renamed into place. A
    failure before the renames leaves none of the files changed (the renames
    themselves are each atomic).

    Args:
        items (Iterable[tuple[str | PathLike, str]]): (path, text) pairs; the
            folders must exist.

    Raises:
        InputError: a folder does not exist.
        OSError: a file cannot be written (the temporary files are removed).
    """
    items = [(Path(p), t) for p, t in items]
    for path, _ in items:
        if not path.parent.is_dir():
            raise InputError(f"the folder of {path} does not exist")
    umask = os.umask(0)
    os.umask(umask)
    staged: list[tuple[str, Path]] = []
    try:
        for path, text in items:
            fd, tmp = tempfile.mkstemp(
                prefix=f".{path.name}.", suffix=".tmp", dir=path.parent
            )
            staged.append((tmp, path))
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            os.chmod(tmp, 0o666 & ~umask)
        for tmp, path in staged:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise
    return [p for p, _ in items]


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


def read_json(path: str | os.PathLike) -> Any | None:
    """The JSON in ``path``, or None if it is missing or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
