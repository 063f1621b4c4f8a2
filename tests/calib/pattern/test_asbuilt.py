"""The pattern as made (calib/pattern/asbuilt.py): the reference square's four
readings solved exactly on exact readings; the printed angle's sigma covering
with S_eff = sqrt(S^2 + q^2 / 12) (and not without the q term); the 3-sigma
refusal at its nominal rate; the mirror exact for the symmetric design and not
for an asymmetric one; the parser's resolution and refusals; the default
tolerance inside the window the interval's two requirements leave."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcstats import coverage_bounds

from focalgrid.calib.core import InputError
from focalgrid.calib.estimate import ALPHA_STAR_DEG, BETA_STAR_DEG
from focalgrid.calib.pattern import (
    PROCESS_TOLERANCES,
    PrintShape,
    angle_from_metric,
    cell_matrix,
    parse_as_built,
    readings_from_metric,
    solve_readings,
    symmetric_directions_deg,
)
from focalgrid.calib.pattern.asbuilt import MAX_READINGS_Z
from focalgrid.calib.synth.synthetic import printer_affine

SYM = symmetric_directions_deg(ALPHA_STAR_DEG)
N = 185.0


def _random_print(rng):
    """A printer's scales and skew (as in the issue: a few tenths of a per cent,
    a few tenths of a degree), in any orientation on the bed."""
    return printer_affine(
        1 + rng.uniform(-0.006, 0.006),
        1 + rng.uniform(-0.006, 0.006),
        rng.uniform(-0.3, 0.3),
        bed_angle_deg=rng.choice([0.0, 90.0, rng.uniform(0, 180)]),
    )


def test_symmetric_directions_are_the_designs():
    assert SYM == pytest.approx((56.78908924, 123.21091076), abs=1e-8)
    assert SYM[1] - SYM[0] == pytest.approx(ALPHA_STAR_DEG, abs=1e-12)


def test_exact_readings_give_the_print_exactly():
    """Readings that are the printed lengths themselves give G, the scales, the
    skew and the printed angle to rounding, with a zero residual."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        A = _random_print(rng)
        G = A.T @ A
        nominal = (rng.uniform(100, 280), rng.uniform(100, 200))
        r = solve_readings(readings_from_metric(G, nominal), nominal, 0.05)
        assert np.allclose(r.metric, G, rtol=0, atol=1e-12)
        assert r.chi2 < 1e-12
        shape = PrintShape.from_readings(r)
        assert np.allclose(shape.metric, G, rtol=0, atol=1e-12)
        assert shape.scale_x == pytest.approx(np.linalg.norm(A[:, 0]), abs=1e-12)
        assert shape.scale_y == pytest.approx(np.linalg.norm(A[:, 1]), abs=1e-12)
        cos_xy = G[0, 1] / math.sqrt(G[0, 0] * G[1, 1])
        assert shape.skew_deg == pytest.approx(
            math.degrees(math.asin(cos_xy)), abs=1e-9
        )
        # the printed angle between the printed families, by their images under A
        a1, a2 = (
            A @ [math.cos(math.radians(t)), math.sin(math.radians(t))] for t in SYM
        )
        truth = math.acos(a1 @ a2 / np.linalg.norm(a1) / np.linalg.norm(a2))
        assert shape.angle_rad(SYM) == pytest.approx(truth, abs=1e-12)


def test_the_skew_sign_and_the_diagonals():
    """A print whose axes meet at an acute angle at the lower-left corner A has
    D1 = AC longer than D2 = BD, and a positive skew."""
    G = (A := printer_affine(1.0, 1.0, 0.2)).T @ A
    X, Y, D1, D2 = readings_from_metric(G, (N, N))
    assert D1 > D2
    s = PrintShape.from_readings(solve_readings([X, Y, D1, D2], (N, N), 0.05))
    assert s.skew_deg == pytest.approx(0.2, abs=1e-9)


def _coverage(trials: int, sigma: float, q: float, with_q: bool, seed: int):
    """Readings = truth + N(0, S), rounded to q: the fraction of 95 % intervals of
    the printed angle that hold the truth, and the fraction refused."""
    rng = np.random.default_rng(seed)
    hits = refused = 0
    for _ in range(trials):
        A = _random_print(rng)
        G = A.T @ A
        truth = angle_from_metric(G, SYM)
        L = readings_from_metric(G, (N, N)) + rng.normal(0, sigma, 4)
        L = np.round(L / q) * q
        r = solve_readings(L, (N, N), sigma, [q if with_q else 0.0] * 4)
        if r.chi2 > MAX_READINGS_Z**2:
            refused += 1
            continue
        s = PrintShape.from_readings(r)
        hits += abs(s.angle_rad(SYM) - truth) <= 1.96 * s.angle_std_rad(SYM)
    return hits / (trials - refused), refused / trials


@pytest.mark.parametrize(("sigma", "q"), [(0.05, 0.1), (0.2, 0.5)])
def test_the_angles_interval_covers_with_the_typed_resolution(sigma, q):
    """With S_eff the 95 % interval of the printed angle holds the truth 95 % of
    the time (both sides checked), and the 3-sigma test refuses at its nominal
    0.27 %; without the resolution's q^2/12 the interval under-covers (the check
    can fail)."""
    trials = 4000
    cov, refused = _coverage(trials, sigma, q, True, seed=23)
    lo, hi = coverage_bounds(trials, 0.95)
    assert lo <= cov <= hi, cov
    kept_lo, kept_hi = coverage_bounds(trials, 1 - 2 * 0.0013499)
    assert kept_lo <= 1 - refused <= kept_hi, refused
    cov_without, _ = _coverage(trials, sigma, q, False, seed=23)
    assert cov_without < lo, cov_without


def test_the_angles_sigma_is_the_closed_form_for_the_symmetric_design():
    """Only X and Y inform the symmetric design's angle: sigma_alpha =
    sin(alpha) S sqrt(1/NX^2 + 1/NY^2)."""
    r = solve_readings(
        readings_from_metric(np.eye(2), (280.0, 180.0)), (280.0, 180.0), 0.05
    )
    s = PrintShape.from_readings(r)
    a = math.radians(ALPHA_STAR_DEG)
    closed = math.sin(a) * 0.05 * math.sqrt(1 / 280.0**2 + 1 / 180.0**2)
    assert s.angle_std_rad(SYM) == pytest.approx(closed, rel=1e-4)


def test_the_mirror_is_exact_for_the_symmetric_design():
    """Seen from behind (the skew's sign flipped, D1 and D2 swapped) the symmetric
    design's printed angle is exactly the same; an asymmetric design's is not,
    nor a checkerboard's."""
    rng = np.random.default_rng(7)
    asym = (40.0, 40.0 + ALPHA_STAR_DEG)
    worst = 0.0
    for _ in range(500):
        A = _random_print(rng)
        G = A.T @ A
        X, Y, D1, D2 = readings_from_metric(G, (N, N))
        s = PrintShape.from_readings(solve_readings([X, Y, D1, D2], (N, N), 0.05))
        swapped = PrintShape.from_readings(solve_readings([X, Y, D2, D1], (N, N), 0.05))
        assert swapped.skew_rad == pytest.approx(-s.skew_rad, abs=1e-15)
        assert swapped.angle_rad(SYM) == pytest.approx(s.angle_rad(SYM), abs=1e-14)
        assert s.mirrored().angle_rad(SYM) == pytest.approx(s.angle_rad(SYM), abs=1e-14)
        worst = max(worst, abs(swapped.angle_rad(asym) - s.angle_rad(asym)))
        edges = (0.0, 90.0)
        assert swapped.angle_rad(edges) - math.pi / 2 == pytest.approx(
            math.pi / 2 - s.angle_rad(edges), abs=1e-12
        )
    assert math.degrees(worst) > 0.1


def test_the_typed_decimals_are_the_resolution():
    s = parse_as_built("185.30,185,261.7,261.6@185", 0.05)
    assert s.readings.resolution_mm == pytest.approx((0.01, 1.0, 0.1, 0.1))
    assert s.readings.effective_sigma_mm[1] == pytest.approx(
        math.sqrt(0.05**2 + 1 / 12)
    )
    assert parse_as_built("exact").is_exact
    rect = parse_as_built("280.1,180.0,332.9,333.0@280,180", 0.05)
    assert rect.readings.nominal_mm == (280.0, 180.0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("185,185,261.6@185", "four readings"),
        ("185,185,261.6,261.6", "X,Y,D1,D2@N"),
        ("185,185,261.6,261.6@", "nominal"),
        ("185,185,261.6,abc@185", "D2 must be a length"),
        ("185,-185,261.6,261.6@185", "Y must be a length"),
        ("18.5,185,261.6,261.6@185", "X = 18.5 mm is -90 % off"),
        ("185.3,184.9,261.8,261.3@185", "inconsistent"),
    ],
)
def test_bad_readings_are_refused_in_one_line(text, match):
    with pytest.raises(InputError, match=match) as exc:
        parse_as_built(text, 0.05)
    assert "\n" not in str(exc.value)


def test_the_default_tolerance_is_inside_the_window_the_interval_leaves():
    """The issue's two requirements on the default: a 0.5 % x/y mismatch (with
    0.1 deg of skew, second order for the symmetric design) inside the 95 %
    interval needs 1.96 tau >= 0.5 % at every tilt, and the pattern's part at
    most 0.7 % of f at the designed pose needs tau / sin^2(beta*) <= 0.7 %. Both
    sides scale as 1 / sin^2(beta), so every process's tau sits in
    [0.255 %, 0.40 %]."""
    a = math.radians(ALPHA_STAR_DEG)
    b = math.radians(BETA_STAR_DEG)
    for name, tol in PROCESS_TOLERANCES.items():
        shape = PrintShape.process_default(name)
        sigma_alpha = shape.angle_std_rad(SYM)
        assert sigma_alpha == pytest.approx(math.sin(a) * tol.mismatch, rel=1e-6)
        # the pattern's part of sigma_f / f at beta*: sigma_alpha / (sin a sin^2 b)
        part = sigma_alpha / (math.sin(a) * math.sin(b) ** 2)
        assert part <= 0.007
        # the worst print: its f error at beta* (exact vanishing points)
        A = printer_affine(1.003, 0.998, 0.1)
        shift = angle_from_metric(A.T @ A, SYM) - a
        df = shift / (math.sin(a) * math.sin(b) ** 2)
        assert abs(df) <= 1.96 * part
        assert 0.005 / 1.96 <= tol.mismatch <= 0.007 * math.sin(b) ** 2


def test_a_cell_matrix_has_the_metric():
    C = cell_matrix(0.004, 0.002, (25.0, 20.0))
    M = (
        np.diag([25.0, 20.0])
        @ np.array([[1.004, 0.002], [0.002, 0.996]])
        @ np.diag([25.0, 20.0])
    )
    assert np.allclose(C.T @ C, M, rtol=0, atol=1e-12)
    assert C[1, 0] == 0.0
