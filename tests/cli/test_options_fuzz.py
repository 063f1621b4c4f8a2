"""Property-based fuzzing of the command line's option parsers (issue 25): pairs
(resolution, board, cell, sheet, bed), distortion text, the principal point,
export specs, formats, pixel counts and every number. Any text is either
parsed into finite values of the right kind and range, or refused with the
parser's own error (InputError, or argparse's ArgumentTypeError): never another
exception; and through the whole parser a refusal is one line and status 2."""

from __future__ import annotations

import argparse
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from focalgrid.cad.options import parse_bed, parse_formats, parse_sheet
from focalgrid.calib.camera import Distortion, parse_principal_point
from focalgrid.calib.camera.writers import parse_export
from focalgrid.calib.checkerboard.corners import parse_board
from focalgrid.calib.core import InputError, parse_pair
from focalgrid.calib.options import DetectionOptions
from focalgrid.cli import build_parser, main
from focalgrid.cli.common import (
    finite_float,
    parse_point,
    parse_resolution,
    pixel_count,
    positive_float,
    whole_int,
)

FUZZ = settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
number_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "1e309",
            "-0",
            "",
            " ",
            "1_000",
            "0x10",
            "٣",
            "1e-400",
            "+5",
            "9" * 5000,
        ]
    ),
)
texts = st.one_of(
    st.text(max_size=40),
    st.lists(number_text, max_size=7).map(",".join),
    st.tuples(number_text, number_text).map("x".join),
    st.tuples(st.lists(number_text, max_size=5).map(",".join), number_text).map(
        "@".join
    ),
)
REFUSED = (InputError, argparse.ArgumentTypeError)


def _finite(*values) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@FUZZ
@given(text=texts, kind=st.sampled_from([int, float]))
def test_parse_pair(text, kind):
    try:
        a, b = parse_pair(text, kind, "bad pair")
    except REFUSED:
        return
    assert isinstance(a, kind) and isinstance(b, kind)


@FUZZ
@given(text=texts)
def test_resolution_board_cell_sheet_bed(text):
    for parse, low in ((parse_resolution, 16), (parse_board, 3)):
        try:
            w, h = parse(text)
        except REFUSED:
            pass
        else:
            assert isinstance(w, int) and isinstance(h, int) and min(w, h) >= low
    for parse in (parse_sheet, parse_bed):
        try:
            w, h = parse(text)
        except REFUSED:
            pass
        else:
            assert _finite(w, h) and w > 0 and h > 0
    try:
        cell = DetectionOptions(board="9x6", cell=text).check().cell
    except REFUSED:
        pass
    else:
        assert _finite(*cell) and min(cell) > 0


@FUZZ
@given(text=texts)
def test_distortion_text(text):
    try:
        d = Distortion.parse(text)
    except REFUSED:
        return
    assert _finite(*d.coefficients)
    assert d.reference_focal_px is None or (
        _finite(d.reference_focal_px) and d.reference_focal_px > 0
    )


@FUZZ
@given(text=texts)
def test_principal_point_text(text):
    for parse in (parse_principal_point, parse_point):
        try:
            x, y = parse(text)
        except REFUSED:
            continue
        assert _finite(x, y)


@FUZZ
@given(
    fmt=st.sampled_from(["json", "opencv", "kalibr", "bogus", ""]),
    path=st.text(max_size=20),
    sep=st.sampled_from(["=", ":", ""]),
)
def test_export_spec(fmt, path, sep):
    try:
        e = parse_export(f"{fmt}{sep}{path}")
    except REFUSED:
        return
    assert e.format in ("json", "opencv", "kalibr") and str(e.path).strip()


@FUZZ
@given(text=texts)
def test_formats_numbers_and_counts(text):
    try:
        assert parse_formats(text)
    except REFUSED:
        pass
    for parse, check in (
        (finite_float, _finite),
        (positive_float, lambda v: _finite(v) and v > 0),
        (whole_int, lambda v: isinstance(v, int)),
        (pixel_count, lambda v: isinstance(v, int) and v >= 1),
    ):
        try:
            v = parse(text)
        except REFUSED:
            continue
        assert check(v), (parse.__name__, text, v)


#: Options whose values are parsed before any work (no file read, nothing
#: written): any text they are given is refused in one line or accepted.
OPTIONS = [
    ("design", "--lens"),
    ("design", "--resolution"),
    ("design", "--principal-point"),
    ("design", "--lines"),
    ("design", "--kappa"),
    ("calibrate", "--distortion"),
    ("calibrate", "--board"),
    ("calibrate", "--cell"),
    ("calibrate", "--angle"),
    ("calibrate", "--max-pixels"),
    ("fabricate", "--sheet"),
    ("fabricate", "--formats"),
    ("verify", "--samples"),
]


@pytest.fixture(scope="module")
def parser():
    return build_parser()


@FUZZ
@given(option=st.sampled_from(OPTIONS), text=texts)
def test_the_parser_refuses_in_one_line(parser, capsys, option, text):
    command, name = option
    argv = [command, f"{name}={text}"]
    if command == "calibrate":
        argv.insert(1, "x.png")
    elif command == "fabricate":
        argv += ["--design", "d.json", "--out", "o"]
    try:
        parser.parse_args(argv)
    except SystemExit as exc:
        err = capsys.readouterr().err
        assert exc.code == 2
        assert err.count("\n") == 1 and err.startswith(f"focalgrid {command}: error:")
        assert "Traceback" not in err


def test_main_returns_2_for_a_refused_value(capsys):
    # the same path as the fuzz above, through main (in-process callers get a
    # status, not SystemExit)
    assert main(["design", "--lens=nan"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
