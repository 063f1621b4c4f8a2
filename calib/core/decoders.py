"""What native decoders print, caught: libpng's "libpng error: ...", FFmpeg's
"[mov,mp4,...] moov atom not found", libtiff's errors through OpenCV's log.

They write straight to the process's standard error (file descriptor 2), past
Python's ``sys.stderr``, so :func:`native_messages` points descriptor 2 at a
temporary file while a decoder runs and hands back what was written: the caller
puts it into its one-line error, or drops it when the decode succeeded. (For the
block's few milliseconds, other threads' writes to descriptor 2 are caught too.)
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["NativeMessages", "native_messages"]

#: At most this much of the caught text is kept.
_KEEP_BYTES = 4096


class NativeMessages:
    """The text a decoder wrote to descriptor 2 (filled when the block ends)."""

    def __init__(self) -> None:
        self.text = ""

    def summary(self, limit: int = 160) -> str:
        """The caught messages on one line (their first ``limit`` characters)."""
        one = " ".join(self.text.split())
        return one if len(one) <= limit else one[: limit - 3] + "..."


@contextmanager
def native_messages() -> Iterator[NativeMessages]:
    """Catch what native code writes to file descriptor 2 inside the block.

    Where descriptor 2 cannot be redirected (no such descriptor), the block runs
    unchanged and nothing is caught.
    """
    caught = NativeMessages()
    try:
        if sys.stderr is not None:
            sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield caught
        return
    try:
        try:
            sink = tempfile.TemporaryFile()
        except OSError:  # no room for a temporary file: drop the messages
            sink = open(os.devnull, "w+b")
        with sink:
            os.dup2(sink.fileno(), 2)
            try:
                yield caught
            finally:
                os.dup2(saved, 2)
                try:
                    sink.seek(0)
                    caught.text = sink.read(_KEEP_BYTES).decode("utf-8", "replace")
                except OSError:
                    caught.text = ""
    finally:
        os.close(saved)
