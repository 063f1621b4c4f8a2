"""An image's size from its header, the pixel limit checked before decoding, and
the decoders' messages caught (issue 25)."""

from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest
from hostile import png_header
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from focalgrid.calib.core import (
    DEFAULT_MAX_PIXELS,
    InputError,
    header_size,
    max_pixels,
    read_image,
    set_max_pixels,
)

ENDINGS = [".png", ".jpg", ".tif", ".bmp", ".webp", ".ppm", ".pgm", ".pbm", ".pam",
           ".pfm", ".hdr", ".jp2", ".ras", ".gif", ".avif"]  # fmt: skip


@pytest.mark.parametrize("ending", ENDINGS)
def test_the_header_gives_the_size_of_what_opencv_writes(ending):
    img = (np.random.default_rng(0).random((123, 257, 3)) * 255).astype(np.uint8)
    if ending in (".pfm", ".hdr"):
        img = img.astype(np.float32) / 255
    elif ending in (".pgm", ".pbm"):
        img = img[..., 0]
    if not cv2.haveImageWriter("x" + ending):
        pytest.skip(f"this OpenCV writes no {ending}")
    ok, buf = cv2.imencode(ending, img)
    assert ok
    assert header_size(buf.tobytes()) == (257, 123)


def test_exr_and_bigtiff_headers():
    attr = (
        b"dataWindow\0box2i\0"
        + struct.pack("<i", 16)
        + struct.pack("<iiii", 0, 0, 4999, 2999)
    )
    exr = (
        b"\x76\x2f\x31\x01"
        + b"\x02\0\0\0"
        + b"channels\0chlist\0"
        + struct.pack("<i", 0)
        + attr
        + b"\0"
    )
    assert header_size(exr) == (5000, 3000)
    entries = struct.pack("<HHQQ", 256, 16, 1, 70000) + struct.pack(
        "<HHQQ", 257, 4, 1, 60000
    )
    big = b"II+\0" + struct.pack("<HHQ", 8, 0, 16) + struct.pack("<Q", 2) + entries
    assert header_size(big) == (70000, 60000)
    assert header_size(png_header(100000, 7)) == (100000, 7)


@settings(max_examples=400, deadline=None, derandomize=True)
@given(
    magic=st.sampled_from(
        [
            b"",
            b"\x89PNG\r\n\x1a\n",
            b"\xff\xd8",
            b"II*\0",
            b"MM\0*",
            b"II+\0",
            b"BM",
            b"RIFF\0\0\0\0WEBPVP8 ",
            b"GIF89a",
            b"P5",
            b"PF",
            b"\x76\x2f\x31\x01",
            b"#?RADIANCE\n",
            b"\xff\x4f\xff\x51",
            b"\x59\xa6\x6a\x95",
            b"\0\0\0\x18ftypavif",
        ]
    ),
    rest=st.binary(max_size=300),
)
def test_any_header_gives_a_size_or_none(magic, rest):
    size = header_size(magic + rest)
    assert size is None or (
        len(size) == 2 and all(isinstance(v, int) and v >= 0 for v in size)
    )


@settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    magic=st.sampled_from(
        [
            b"\x89PNG\r\n\x1a\n",
            b"\xff\xd8\xff\xe0",
            b"II*\0",
            b"BM",
            b"GIF89a",
            b"P6\n",
            b"RIFF\0\0\0\0WEBP",
        ]
    ),
    rest=st.binary(min_size=0, max_size=2000),
)
def test_damaged_images_are_refused_in_one_error(tmp_path, capfd, magic, rest):
    path = tmp_path / "damaged.img"
    path.write_bytes(magic + rest)
    try:
        img = read_image(path)
    except InputError as exc:
        assert "\n" not in str(exc).strip()
    else:
        assert img.size > 0
    out, err = capfd.readouterr()
    assert err == "" and out == ""  # nothing printed by a decoder


def test_a_header_beyond_the_limit_is_refused_before_decoding(tmp_path, monkeypatch):
    path = tmp_path / "huge.png"
    path.write_bytes(png_header(30000, 30000) + b"\0" * 100)

    def no_decode(*a, **k):
        raise AssertionError("decoded a refused image")

    monkeypatch.setattr(cv2, "imdecode", no_decode)
    with pytest.raises(InputError, match=r"900 MP\), above the limit of 200 MP"):
        read_image(path)


def test_the_limit_can_be_raised_and_lowered(tmp_path):
    path = tmp_path / "small.png"
    cv2.imwrite(str(path), np.zeros((100, 120), np.uint8))
    try:
        assert set_max_pixels(12000) == 12000
        assert read_image(path).shape == (100, 120)
        set_max_pixels(11999)
        with pytest.raises(InputError, match="--max-pixels"):
            read_image(path)
        with pytest.raises(InputError):
            set_max_pixels(0)
    finally:
        set_max_pixels(None)
    assert max_pixels() == DEFAULT_MAX_PIXELS


@pytest.mark.parametrize("quality", [60, 80, 90, 97])
@pytest.mark.parametrize(
    ("factor", "expected"),
    [(None, (2, 2)), ("422", (2, 1)), ("444", (1, 1))],
)
def test_jpeg_chroma_reads_the_subsampling_and_the_table_scale(
    quality, factor, expected
):
    from focalgrid.calib.core import jpeg_chroma

    img = (np.random.default_rng(1).random((48, 80, 3)) * 255).astype(np.uint8)
    params = [cv2.IMWRITE_JPEG_QUALITY, quality]
    if factor is not None:
        code = {"422": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422,
                "444": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444}[factor]  # fmt: skip
        params += [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, code]
    _ok, buf = cv2.imencode(".jpg", img, params)
    info = jpeg_chroma(buf.tobytes())
    assert info.subsampling == expected
    assert info.subsampled == (expected != (1, 1))
    # IJG's scaling of its table: 200 - 2q per cent (rounded per entry)
    assert info.chroma_scale == pytest.approx((200 - 2 * quality) / 100, abs=0.02)


def test_jpeg_chroma_is_none_for_grey_other_formats_and_cut_headers():
    from focalgrid.calib.core import jpeg_chroma

    img = (np.random.default_rng(2).random((32, 32, 3)) * 255).astype(np.uint8)
    _grey_ok, grey = cv2.imencode(".jpg", img[..., 0])
    _png_ok, png = cv2.imencode(".png", img)
    _jpg_ok, jpg = cv2.imencode(".jpg", img)
    assert jpeg_chroma(grey.tobytes()) is None  # one component
    assert jpeg_chroma(png.tobytes()) is None
    head = jpg.tobytes()
    assert jpeg_chroma(head) is not None
    for cut in (2, 20, 100, 150):
        assert jpeg_chroma(head[:cut]) is None
    assert jpeg_chroma(b"") is None


@given(st.binary(max_size=400))
@settings(max_examples=200, suppress_health_check=[HealthCheck.too_slow])
def test_jpeg_chroma_never_raises_on_bytes(data):
    from focalgrid.calib.core import jpeg_chroma

    out = jpeg_chroma(b"\xff\xd8" + data)
    assert out is None or out.subsampling[0] >= 1
