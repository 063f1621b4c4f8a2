"""The ground floor of the calibrator: its error types, file and image I/O
(atomic writes, ``WxH`` pairs, JSON of numpy values, images as float grey, the sRGB
curve) and the small statistics the estimators share (the interval's quantile,
first-order propagation). Uses no other room.
"""

from __future__ import annotations

from .errors import FocalgridError, InputError, NotObservableError, PatternNotFoundError
from .fileio import (
    json_default,
    parse_pair,
    read_json,
    write_json_atomic,
    write_text_atomic,
    write_texts_atomic,
)
from .imageio import (
    colour_planes,
    linear_to_srgb8,
    load_image,
    read_image,
    split_image,
    srgb_to_linear,
    to_grey,
)
from .stats import propagate_variance, quantile

__all__ = [
    "FocalgridError",
    "InputError",
    "NotObservableError",
    "PatternNotFoundError",
    "colour_planes",
    "json_default",
    "linear_to_srgb8",
    "load_image",
    "parse_pair",
    "propagate_variance",
    "quantile",
    "read_image",
    "read_json",
    "split_image",
    "srgb_to_linear",
    "to_grey",
    "write_json_atomic",
    "write_text_atomic",
    "write_texts_atomic",
]
