"""``focalgrid calibrate``'s options: negative values in both the ``=`` and the
space form (issue 13)."""

import pytest

from focalgrid.cli import build_parser
from focalgrid.cli.common import join_negative_values

DIST = "-0.2659,-0.0414,0.0020,-0.0003,0.2419"


def _parse(argv):
    parser = build_parser()
    return parser.parse_args(join_negative_values(parser, argv))


@pytest.mark.parametrize("form", ["space", "equals"])
@pytest.mark.parametrize(
    ("option", "value", "dest"),
    [
        ("--distortion", DIST, "distortion"),
        ("--distortion", "-0.2@536.45", "distortion"),
        ("--principal-point", "-3.5,240", "principal_point"),
        ("--board", "-9x6", "board"),
    ],
)
def test_negative_values_both_forms(form, option, value, dest):
    argv = ["calibrate", "x.png"]
    argv += [option, value] if form == "space" else [f"{option}={value}"]
    args = _parse(argv)
    assert getattr(args, dest) == value


@pytest.mark.parametrize("form", ["space", "equals"])
def test_a_negative_angle_is_taken_as_its_value_and_refused(form, capsys):
    argv = ["calibrate", "x.png"]
    argv += ["--angle", "-90"] if form == "space" else ["--angle=-90"]
    with pytest.raises(SystemExit):
        _parse(argv)
    err = capsys.readouterr().err
    assert "argument --angle: the angle must be degrees in (0, 180)" in err
    assert "'-90'" in err and "expected one argument" not in err


def test_without_the_join_argparse_fails():
    # the defect the join fixes (so that the test above can fail)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["calibrate", "x.png", "--distortion", DIST])


def test_flags_and_positionals_are_left_alone():
    argv = ["calibrate", "--json", "x.png", "--", "-1,2"]
    assert join_negative_values(build_parser(), argv) == argv
    args = _parse(["calibrate", "x.png", "--json", "--board", "9x6"])
    assert args.json and args.board == "9x6" and args.distortion is None


def test_space_form_end_to_end(tmp_path, capsys):
    # the option reaches the calibrator: a bad image fails after parsing (exit 2,
    # a one-line error), not with argparse's "expected one argument"
    from focalgrid.cli import main

    rc = main(["calibrate", str(tmp_path / "none.png"), "--distortion", DIST])
    err = capsys.readouterr().err
    assert rc == 2 and "expected one argument" not in err
