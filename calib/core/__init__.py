"""The ground floor of the calibrator: its error types, file and image I/O
(atomic writes of text and bytes, capped reads of small input files, ``WxH``
pairs, JSON of numpy values, images as float grey with a pixel limit checked on
the header, the decoders' messages caught, the sRGB curve) and the small
statistics the estimators share (the interval's quantile, first-order
propagation). Uses no other room.
"""

from __future__ import annotations

from .decoders import NativeMessages, native_messages
from .errors import FocalgridError, InputError, NotObservableError, PatternNotFoundError
from .fileio import (
    MAX_INT_DIGITS,
    bracket_depth,
    check_output_path,
    describe_os_error,
    is_file,
    json_default,
    loads_json_capped,
    not_a_file,
    parse_pair,
    read_json,
    read_text_capped,
    write_bytes_atomic,
    write_error,
    write_files_atomic,
    write_json_atomic,
    write_text_atomic,
    write_texts_atomic,
)
from .imageheader import HEADER_BYTES, JpegChroma, header_size, jpeg_chroma
from .imageio import (
    BYTES_PER_PIXEL,
    DEFAULT_MAX_PIXELS,
    check_pixels,
    colour_planes,
    linear_to_srgb8,
    load_image,
    max_pixels,
    read_image,
    set_max_pixels,
    split_image,
    srgb_to_linear,
    to_grey,
)
from .stats import propagate_variance, quantile

__all__ = [
    "BYTES_PER_PIXEL",
    "DEFAULT_MAX_PIXELS",
    "HEADER_BYTES",
    "MAX_INT_DIGITS",
    "FocalgridError",
    "InputError",
    "JpegChroma",
    "NativeMessages",
    "NotObservableError",
    "PatternNotFoundError",
    "bracket_depth",
    "check_output_path",
    "check_pixels",
    "colour_planes",
    "describe_os_error",
    "header_size",
    "is_file",
    "jpeg_chroma",
    "json_default",
    "linear_to_srgb8",
    "load_image",
    "loads_json_capped",
    "max_pixels",
    "native_messages",
    "not_a_file",
    "parse_pair",
    "propagate_variance",
    "quantile",
    "read_image",
    "read_json",
    "read_text_capped",
    "set_max_pixels",
    "split_image",
    "srgb_to_linear",
    "to_grey",
    "write_bytes_atomic",
    "write_error",
    "write_files_atomic",
    "write_json_atomic",
    "write_text_atomic",
    "write_texts_atomic",
]
