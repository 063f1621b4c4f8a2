"""calib/core/decoders.py: what a native decoder writes to descriptor 2 is caught,
put into the one-line error, and the descriptor restored (issue 25)."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from focalgrid.calib.core import InputError, read_image
from focalgrid.calib.core.decoders import native_messages


def test_native_messages_are_caught_and_descriptor_2_restored(capfd):
    with native_messages() as said:
        os.write(2, b"libfoo: something broke\n")
    assert said.text == "libfoo: something broke\n"
    assert said.summary() == "libfoo: something broke"
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"


def test_a_truncated_png_names_what_libpng_said(tmp_path, capfd):
    path = tmp_path / "t.png"
    _ok, buf = cv2.imencode(".png", np.full((200, 200), 128, np.uint8))
    path.write_bytes(buf.tobytes()[:80])
    with pytest.raises(InputError, match="not an image OpenCV can read"):
        read_image(path)
    assert capfd.readouterr().err == ""
