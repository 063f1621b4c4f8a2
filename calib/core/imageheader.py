"""An image file's width and height from its header, without decoding it: so that
an image too large to decode within the pixel limit (:mod:`.imageio`) is refused
before its pixels are allocated.

The formats OpenCV reads are parsed minimally (the fields that give the size and
nothing else): PNG, JPEG, TIFF and BigTIFF, BMP, WebP, GIF, the Netpbm family
(PBM/PGM/PPM/PAM) and PFM, OpenEXR, Radiance HDR, JPEG 2000 (JP2 and the bare
codestream), Sun raster and AVIF/HEIF. Any other format gives None (it is then
decoded under OpenCV's own limit and checked afterwards).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

__all__ = ["HEADER_BYTES", "JpegChroma", "header_size", "jpeg_chroma"]

#: How much of the file is read to find the size: JPEG's SOF may follow EXIF
#: and ICC segments of up to 64 KiB each.
HEADER_BYTES = 1 << 20


def header_size(head: bytes) -> tuple[int, int] | None:
    """(width, height) in pixels from the first bytes of an image file, or None
    when the format is not one of those listed in the module docstring or its
    header is cut short."""
    for parse in _PARSERS:
        try:
            size = parse(head)
        except (struct.error, IndexError, ValueError):
            size = None
        if size is not None:
            w, h = (int(v) for v in size)
            return (w, h) if w >= 0 and h >= 0 else None
    return None


def _png(b: bytes):
    if b[:8] != b"\x89PNG\r\n\x1a\n" or b[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", b[16:24])


#: JPEG start-of-frame markers (baseline, progressive, lossless, arithmetic).
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _jpeg(b: bytes):
    if b[:2] != b"\xff\xd8":
        return None
    i = 2
    while i + 4 <= len(b):
        if b[i] != 0xFF:
            return None
        marker = b[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # no length
            i += 2
            continue
        (length,) = struct.unpack(">H", b[i + 2 : i + 4])
        if marker in _SOF:
            h, w = struct.unpack(">HH", b[i + 5 : i + 9])
            return w, h
        if marker == 0xDA:  # scan data before any frame header
            return None
        i += 2 + length
    return None


#: The IJG (libjpeg) standard chrominance quantisation table, in natural order
#: (ITU-T T.81 K.2), which a quality q scales by s(q) = 5000 / q below 50 and
#: 200 - 2 q from 50 (per cent).
IJG_CHROMA = (
    (17, 18, 24, 47, 99, 99, 99, 99),
    (18, 21, 26, 66, 99, 99, 99, 99),
    (24, 26, 56, 99, 99, 99, 99, 99),
    (47, 66, 99, 99, 99, 99, 99, 99),
) + ((99,) * 8,) * 4
#: The zigzag order of a DQT segment's 64 values (their positions in the block).
_ZIGZAG = (
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5,
    12, 19, 26, 33, 40, 48, 41, 34, 27, 20, 13, 6, 7, 14, 21, 28,
    35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51,
    58, 59, 52, 45, 38, 31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63,
)  # fmt: skip


@dataclass(frozen=True)
class JpegChroma:
    """How a JPEG file stores its colour (:func:`jpeg_chroma`).

    Attributes:
        subsampling (tuple[int, int]): the chroma's horizontal and vertical
            subsampling (2, 2 for 4:2:0; 2, 1 for 4:2:2; 1, 1 for 4:4:4).
        chroma_scale (float): the chroma quantisation table's scale relative to
            :data:`IJG_CHROMA` (the median of the 15 lowest frequencies' ratios:
            IJG quality 90 is 0.2, 80 is 0.4, 97 is 0.06).
    """

    subsampling: tuple[int, int]
    chroma_scale: float

    @property
    def subsampled(self) -> bool:
        """Whether the chroma has fewer samples than the luma."""
        return self.subsampling != (1, 1)

    def to_dict(self) -> dict:
        """Plain numbers for ``--json``."""
        h, v = self.subsampling
        name = {(1, 1): "4:4:4", (2, 1): "4:2:2", (2, 2): "4:2:0"}.get((h, v))
        return {
            "subsampling": name or f"{h}x{v}",
            "chroma_quantisation_scale": float(self.chroma_scale),
        }


def jpeg_chroma(head: bytes) -> JpegChroma | None:
    """The chroma's subsampling and quantisation of a baseline or progressive
    JPEG from its first bytes (the DQT and SOF segments), or None when the file
    is not a three-component YCbCr JPEG or its header is cut short."""
    try:
        return _jpeg_chroma(head)
    except (struct.error, IndexError, ValueError, ZeroDivisionError):
        return None


def _jpeg_chroma(b: bytes) -> JpegChroma | None:
    if b[:2] != b"\xff\xd8":
        return None
    tables: dict[int, list[int]] = {}
    i = 2
    while i + 4 <= len(b):
        if b[i] != 0xFF:
            return None
        marker = b[i + 1]
        if marker == 0xFF:
            i += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):
            i += 2
            continue
        (length,) = struct.unpack(">H", b[i + 2 : i + 4])
        seg = b[i + 4 : i + 2 + length]
        if marker == 0xDB:
            _read_dqt(seg, tables)
        elif marker in _SOF:
            return _frame_chroma(seg, tables)
        elif marker == 0xDA:
            return None
        i += 2 + length
    return None


def _read_dqt(seg: bytes, tables: dict) -> None:
    k = 0
    while k < len(seg):
        pq, tq = seg[k] >> 4, seg[k] & 15
        n = 128 if pq else 64
        vals = seg[k + 1 : k + 1 + n]
        if len(vals) < n:
            raise ValueError("short DQT")
        q = struct.unpack(">64H", vals) if pq else tuple(vals)
        natural = [0] * 64
        for z, pos in enumerate(_ZIGZAG):
            natural[pos] = q[z]
        tables[tq] = natural
        k += 1 + n


def _frame_chroma(seg: bytes, tables: dict) -> JpegChroma | None:
    if seg[5] != 3:
        return None
    comps = [tuple(seg[6 + 3 * c : 9 + 3 * c]) for c in range(3)]
    hs = [c[1] >> 4 for c in comps]
    vs = [c[1] & 15 for c in comps]
    sub = (max(hs) // max(1, hs[1]), max(vs) // max(1, vs[1]))
    table = tables.get(comps[1][2])
    if table is None:
        return None
    std = [v for row in IJG_CHROMA for v in row]
    low = sorted(range(64), key=lambda p: (p // 8 + p % 8, p))[:15]
    ratios = sorted(table[p] / std[p] for p in low)
    return JpegChroma(sub, float(ratios[len(ratios) // 2]))


def _tiff(b: bytes):
    order = {b"II": "<", b"MM": ">"}.get(b[:2])
    if order is None:
        return None
    (magic,) = struct.unpack(order + "H", b[2:4])
    if magic == 42:
        (ifd,) = struct.unpack(order + "I", b[4:8])
        (n,) = struct.unpack(order + "H", b[ifd : ifd + 2])
        entries, size, first = ifd + 2, 12, "HHI"
    elif magic == 43:  # BigTIFF
        (ifd,) = struct.unpack(order + "Q", b[8:16])
        (n,) = struct.unpack(order + "Q", b[ifd : ifd + 8])
        entries, size, first = ifd + 8, 20, "HHQ"
    else:
        return None
    found = {}
    head = struct.calcsize(order + first)
    for k in range(min(n, 4096)):
        e = entries + k * size
        tag, kind, _ = struct.unpack(order + first, b[e : e + head])
        if tag in (256, 257):
            v = b[e + head : e + size]
            fmt = {3: "H", 4: "I", 16: "Q"}.get(kind)
            if fmt is None:
                return None
            found[tag] = struct.unpack(order + fmt, v[: struct.calcsize(fmt)])[0]
    if 256 in found and 257 in found:
        return found[256], found[257]
    return None


def _bmp(b: bytes):
    if b[:2] != b"BM":
        return None
    (dib,) = struct.unpack("<I", b[14:18])
    if dib == 12:
        w, h = struct.unpack("<hh", b[18:22])
    else:
        w, h = struct.unpack("<ii", b[18:26])
    return abs(w), abs(h)


def _webp(b: bytes):
    if b[:4] != b"RIFF" or b[8:12] != b"WEBP":
        return None
    chunk = b[12:16]
    if chunk == b"VP8 ":
        w, h = struct.unpack("<HH", b[26:30])
        return w & 0x3FFF, h & 0x3FFF
    if chunk == b"VP8L":
        (v,) = struct.unpack("<I", b[21:25])
        return (v & 0x3FFF) + 1, ((v >> 14) & 0x3FFF) + 1
    if chunk == b"VP8X":
        w = int.from_bytes(b[24:27], "little") + 1
        h = int.from_bytes(b[27:30], "little") + 1
        return w, h
    return None


def _gif(b: bytes):
    if b[:6] not in (b"GIF87a", b"GIF89a"):
        return None
    return struct.unpack("<HH", b[6:10])


_PNM_TOKEN = re.compile(rb"(?:\s|#[^\n]*\n)*(\d+)")


def _pnm(b: bytes):
    if len(b) < 3 or b[0:1] != b"P" or b[1:2] not in b"1234567":
        return None
    if b[1:2] == b"7":  # PAM: WIDTH and HEIGHT lines
        head = b[: b.find(b"ENDHDR")] if b"ENDHDR" in b else b[:4096]
        w = re.search(rb"\nWIDTH\s+(\d+)", head)
        h = re.search(rb"\nHEIGHT\s+(\d+)", head)
        return (int(w.group(1)), int(h.group(1))) if w and h else None
    m1 = _PNM_TOKEN.match(b, 2)
    m2 = m1 and _PNM_TOKEN.match(b, m1.end())
    if not (m1 and m2) or len(m1.group(1)) > 12 or len(m2.group(1)) > 12:
        return None
    return int(m1.group(1)), int(m2.group(1))


def _pfm(b: bytes):
    if b[:2] not in (b"PF", b"Pf"):
        return None
    m = re.match(rb"P[Ff]\s+(\d{1,12})\s+(\d{1,12})\s", b)
    return (int(m.group(1)), int(m.group(2))) if m else None


def _exr(b: bytes):
    if b[:4] != b"\x76\x2f\x31\x01":
        return None
    i = 8
    while i < len(b) and b[i] != 0:
        end = b.index(b"\0", i)
        name = b[i:end]
        t_end = b.index(b"\0", end + 1)
        (size,) = struct.unpack("<i", b[t_end + 1 : t_end + 5])
        value = b[t_end + 5 : t_end + 5 + size]
        if name == b"dataWindow" and size == 16:
            x0, y0, x1, y1 = struct.unpack("<iiii", value)
            return x1 - x0 + 1, y1 - y0 + 1
        if size < 0:
            return None
        i = t_end + 5 + size
    return None


_HDR_RES = re.compile(rb"\n([-+])([XY]) (\d{1,12}) ([-+])([XY]) (\d{1,12})\n")


def _hdr(b: bytes):
    if not (b.startswith(b"#?RADIANCE") or b.startswith(b"#?RGBE")):
        return None
    m = _HDR_RES.search(b[:65536])
    if not m or m.group(2) == m.group(5):
        return None
    a, c = int(m.group(3)), int(m.group(6))
    return (c, a) if m.group(2) == b"Y" else (a, c)


def _jpeg2000(b: bytes):
    if b[:4] == b"\xff\x4f\xff\x51":  # the bare codestream: SIZ
        x, y, x0, y0 = struct.unpack(">IIII", b[8:24])
        return x - x0, y - y0
    if b[4:12] != b"jP  \r\n\x87\n":
        return None
    i = b.find(b"ihdr")
    if i < 0:
        return None
    h, w = struct.unpack(">II", b[i + 4 : i + 12])
    return w, h


def _sun_raster(b: bytes):
    if b[:4] != b"\x59\xa6\x6a\x95":
        return None
    return struct.unpack(">II", b[4:12])


def _heif(b: bytes):
    if b[4:8] != b"ftyp":
        return None
    i = b.find(b"ispe", 0, 1 << 16)
    if i < 0:
        return None
    return struct.unpack(">II", b[i + 8 : i + 16])


_PARSERS = (
    _png,
    _jpeg,
    _tiff,
    _bmp,
    _webp,
    _gif,
    _pnm,
    _pfm,
    _exr,
    _hdr,
    _jpeg2000,
    _sun_raster,
    _heif,
)
