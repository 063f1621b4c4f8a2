"""calib/grid/unsharp.py: a camera's unsharp mask Q = P + a (P - G_sigma * P) is
undone exactly by its fixed point, whatever the image; its variance is a sigma^2;
a mask of amount 0 changes nothing. (That the mask is found on defocused renders,
and that undoing it removes its bias on f, is in test_defocus.py.)"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from focalgrid.calib.grid.unsharp import UnsharpMask, undo_unsharp


def _sharpen(p, s, a):
    blur = cv2.GaussianBlur(p, (0, 0), s, s, borderType=cv2.BORDER_REFLECT)
    return (p + np.float32(a) * (p - blur)).astype(np.float32)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    sigma=st.floats(0.6, 2.5),
    amount=st.floats(0.1, 1.5),
)
def test_an_unsharp_mask_is_undone_exactly(seed, sigma, amount):
    p = np.random.default_rng(seed).random((48, 64)).astype(np.float32)
    back = undo_unsharp(_sharpen(p, sigma, amount), UnsharpMask(sigma, amount, 0, 0.0))
    assert np.abs(back - p).max() < 2e-4


def test_too_few_rounds_leave_the_mask_partly_on():
    p = np.random.default_rng(1).random((48, 64)).astype(np.float32)
    q = _sharpen(p, 1.5, 1.0)
    one = undo_unsharp(q, UnsharpMask(1.5, 1.0, 0, 0.0), rounds=1)
    assert np.abs(one - p).max() > 1e-2  # (a / (1 + a)) = 0.5 per round


def test_an_amount_of_zero_changes_nothing():
    p = np.random.default_rng(2).random((20, 30)).astype(np.float32)
    assert np.array_equal(undo_unsharp(p, UnsharpMask(1.2, 0.0, 0, 0.0)), p)


def test_the_variance_and_the_dict():
    m = UnsharpMask(1.5, 0.8, 32, 0.004)
    assert m.variance_px2 == pytest.approx(0.8 * 1.5**2)
    assert m.to_dict() == {
        "sigma_px": 1.5,
        "amount": 0.8,
        "variance_px2": m.variance_px2,
        "n_profiles": 32,
        "rms": 0.004,
    }
