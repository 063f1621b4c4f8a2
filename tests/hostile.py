"""Hostile inputs shared by the hostile-input suite (``tests/cli/test_hostile*.py``,
the readers' fuzz tests): damaged images, camera files and designs that once
gave tracebacks, and a way to look at a folder before and after a run ("nothing
left behind")."""

from __future__ import annotations

import hashlib
import json
import os
import struct
import zlib
from pathlib import Path

K = [[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]]
KJ = json.dumps(K)
OCV_K = (
    "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
    "   data: [500,0,320,0,500,240,0,0,1]\n"
)
BLENDER = "focalgrid.blender-camera/1"

#: The hostile suites' frame.
W, H = 640, 480


def write_grid(folder: Path):
    """The default pattern for a 35 mm lens at W x H, drawn with a little noise
    and blur, as ``folder/grid.png``, and its ``folder/design.json``: the inputs
    the hostile cases start from. Returns the image."""
    import cv2
    import numpy as np

    from focalgrid.calib.camera.model import Camera
    from focalgrid.calib.pattern.design import DesignParams, design_pattern
    from focalgrid.calib.synth import synthetic as sy

    cam = Camera(35.0 / 36.0 * W, W, H, ((W - 1) / 2, (H - 1) / 2))
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    img = sy.render_design(
        design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(11)
    ).image
    cv2.imwrite(str(folder / "grid.png"), img)
    design.save(folder / "design.json")
    return img


def png_header(width: int, height: int) -> bytes:
    """A PNG's signature and IHDR claiming ``width`` x ``height`` (8-bit grey),
    and nothing else: a decoder that trusted it would allocate W*H bytes."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    crc = struct.pack(">I", zlib.crc32(chunk) & 0xFFFFFFFF)
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk + crc


def camera_files() -> dict[str, str]:
    """Camera files that are each wrong in one way (name -> text)."""
    deep = 200000
    return {
        "str_matrix.yml": '%YAML:1.0\n---\ncamera_matrix: "abc"\n',
        "alias.yml": "%YAML:1.0\n---\na: &a [1,2,3]\nb: &b [*a,*a,*a,*a]\n"
        "c: [*b,*b,*b,*b]\ncamera_matrix: [*c]\n",
        "alias_noheader.yml": "a: &a [1,2,3]\nb: *a\nK: *a\n",
        "alias_bomb.yml": "%YAML:1.0\n---\n"
        + "".join(
            f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9 if i else ["1"] * 9) + "]\n"
            for i in range(10)
        )
        + "camera_matrix: *a9\n",
        "bigint.json": '{"camera_matrix": [[' + "9" * 5000 + ",0,320],[0,500,240],"
        "[0,0,1]]}",
        "bigint.yml": "%YAML:1.0\n---\nfx: " + "9" * 5000 + "\ncx: 1\ncy: 1\n",
        "deep.json": "[" * deep + "]" * deep,
        "deep_key.json": '{"camera_matrix":' + "[" * deep + "]" * deep + "}",
        "kalibr_deep.yaml": "cam0:\n  intrinsics: [1,1,1,1]\n"
        + "".join(" " * (i + 2) + f"k{i}:\n" for i in range(1000)),
        "kalibr_flow_deep.yaml": "cam0:\n  intrinsics: "
        + "[" * 3000
        + "]" * 3000
        + "\n  resolution: [640, 480]\n",
        "size_str.json": '{"camera_matrix": ' + KJ + ', "image_size": ["a","b"]}',
        "size_word.json": '{"camera_matrix": '
        + KJ
        + ', "image_width": "wide", "image_height": 480}',
        "size_str.yml": "%YAML:1.0\n---\n" + OCV_K + "image_width: abc\n"
        "image_height: 480\n",
        "size_frac.json": '{"camera_matrix": ' + KJ + ', "image_size": [640.5, 480]}',
        "size_neg.json": '{"camera_matrix": ' + KJ + ', "image_size": [-640, 480]}',
        "size_huge.json": '{"camera_matrix": ' + KJ + ', "image_size": [1e300, 480]}',
        "k1_1e308.json": '{"camera_matrix": '
        + KJ
        + ', "dist_coeffs": [1e308,0,0,0,0], "image_size":[640,480]}',
        "k1_folds.json": '{"camera_matrix": '
        + KJ
        + ', "dist_coeffs": [-0.9,0,0,0,0], "image_size":[640,480]}',
        "nan_k.json": '{"camera_matrix": [[NaN,0,320],[0,500,240],[0,0,1]]}',
        "inf_k.json": '{"camera_matrix": [[1e309,0,320],[0,500,240],[0,0,1]]}',
        "skew_row.json": '{"camera_matrix": [[500,0,320],[0,500,240],[1,0,1]]}',
        "fy_far.json": '{"camera_matrix": [[500,0,320],[0,5e6,240],[0,0,1]]}',
        "pp_far.json": '{"camera_matrix": [[500,0,1e7],[0,500,240],[0,0,1]], '
        '"image_size": [640, 480]}',
        "empty.json": "",
        "blank.yml": "   \n\n",
        "null.json": "null",
        "list.json": "[1,2,3]",
        "fx_str.json": '{"fx": "a", "cx": 1, "cy": 2}',
        "fx_list.json": '{"fx": [1], "cx": {}, "cy": 2}',
        "cov_str.json": '{"camera_matrix": ' + KJ + ', "covariance": {"matrix": "x"}}',
        "cov_names.json": '{"camera_matrix": '
        + KJ
        + ', "covariance": {"parameters": 5, "matrix": [[1]]}}',
        "cov_nan.json": '{"camera_matrix": '
        + KJ
        + ', "covariance": {"parameters": ["f"], "matrix": [[NaN]]}}',
        "cov_dof.json": '{"camera_matrix": '
        + KJ
        + ', "covariance": {"parameters": ["f"], "matrix": [[1]], "dof": "x"}}',
        "colmap_bigint.txt": "1 PINHOLE 640 480 " + "9" * 5000 + " 500 320 240\n",
        "colmap_nan.txt": "1 PINHOLE 640 480 nan 500 320 240\n",
        "colmap_size.txt": "1 PINHOLE -640 0 500 500 320 240\n",
        "colmap_two.txt": "1 PINHOLE 640 480 500 500 320 240\n"
        "2 PINHOLE 640 480 500 500 320 240\n",
        "kalibr_str.yaml": "cam0:\n  intrinsics: abc\n  resolution: [640, 480]\n",
        "kalibr_res.yaml": "cam0:\n  intrinsics: [500, 500, 320, 240]\n"
        "  resolution: [a, b]\n",
        "blender_inf.json": '{"schema": "'
        + BLENDER
        + '", "resolution": [1e400, 2], "lens_mm": 1, "sensor_width_mm": 1}',
        "blender_str.json": '{"schema": "'
        + BLENDER
        + '", "resolution": [640, 480], "lens_mm": "x", "sensor_width_mm": 1}',
        "binary.yml": "\x00\x01\x02" * 100,
        "dist_str.json": '{"camera_matrix": ' + KJ + ', "dist_coeffs": "abc"}',
        "dist_ragged.json": '{"camera_matrix": ' + KJ + ', "dist_coeffs": [[1,2],[3]]}',
        "nan_dist.yml": "%YAML:1.0\n---\n"
        + OCV_K
        + "distortion_coefficients: [.nan, 0, 0, 0, 0]\n",
        "str_data.yml": "%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n"
        "   cols: 3\n   dt: d\n   data: abc\n",
        "ros_str.yaml": "image_width: 640\nimage_height: 480\ncamera_matrix:\n"
        "  rows: 3\n  cols: 3\n  data: abc\n",
        "ros_words.yaml": "image_width: 640\nimage_height: 480\ncamera_matrix:\n"
        "  rows: 3\n  cols: 3\n  data: [a, b, c, d, e, f, g, h, i]\n",
        "deep.yml": "%YAML:1.0\n---\nK: " + "[" * 100000 + "]" * 100000 + "\n",
        "deep.xml": '<?xml version="1.0"?>\n<opencv_storage>'
        + "<a>" * 100000
        + "</a>" * 100000
        + "</opencv_storage>\n",
        "xxe.xml": '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM '
        '"file:///etc/passwd">]>\n<opencv_storage><fx>&x;</fx></opencv_storage>\n',
        "latin1.yml": "%YAML:1.0\n---\n# caf\xe9\n",
        # cv2's FileNode.mat() corrupted the heap (free(): invalid next size)
        "matrix_negative_cols.yml": "%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix"
        "\n   rows: 5\n   cols: -1\n   dt: d\n   data: [1]\n",
        "matrix_nd_negative.yml": "%YAML:1.0\n---\ncamera_matrix: "
        "!!opencv-nd-matrix\n   sizes: [ -9 ]\n   dt: d\n   data: [1]\n",
        "matrix_dt_bogus.yml": "%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n"
        "   rows: 3\n   cols: 3\n   dt: zz\n   data: [1,0,0,0,1,0,0,0,1]\n",
    }


#: The names :func:`design_variants` makes.
DESIGN_VARIANTS = (
    "empty.json",
    "not_json.json",
    "list.json",
    "deep.json",
    "schema.json",
    "alpha_str.json",
    "alpha_nan.json",
    "distance_inf.json",
    "bigint.json",
    "lines_bool.json",
    "matrix_str.json",
    "region_shape.json",
    "camera_str.json",
    "camera_width_inf.json",
    "plate_key.json",
    "extra_list.json",
    "one_family.json",
    "negative_width.json",
    "nan_stroke.json",
    "binary.json",
)


def design_variants(good: dict) -> dict[str, str]:
    """Design files that are each wrong in one way (name -> text), made from a
    valid design object ``good``."""

    def edit(**changes):
        d = json.loads(json.dumps(good))
        for k, v in changes.items():
            d[k] = v
        return json.dumps(d)

    one_family = json.loads(json.dumps(good))
    one_family["families"] = one_family["families"][:1]
    neg = json.loads(json.dumps(good))
    neg["families"][0]["strokes"][0]["width0_mm"] = -1.0
    nan_stroke = json.loads(json.dumps(good))
    nan_stroke["families"][1]["strokes"][-1]["p0_mm"][0] = float("nan")
    nan_stroke = json.dumps(nan_stroke)
    out = {
        "empty.json": "",
        "not_json.json": "design: yes\n",
        "list.json": "[]",
        "deep.json": "[" * 200000 + "]" * 200000,
        "schema.json": edit(schema="focalgrid.design/0"),
        "alpha_str.json": edit(alpha_deg="x"),
        "alpha_nan.json": edit(alpha_deg=float("nan")),
        "distance_inf.json": edit(distance_mm=float("inf")),
        "bigint.json": json.dumps(good).replace(
            f'"lines_per_family": {good["lines_per_family"]}',
            '"lines_per_family": ' + "9" * 5000,
        ),
        "lines_bool.json": edit(lines_per_family=True),
        "matrix_str.json": edit(T_cam_plate="abc"),
        "region_shape.json": edit(region_mm=[[0, 0]]),
        "camera_str.json": edit(camera="a camera"),
        "camera_width_inf.json": edit(
            camera={**good["camera"], "width_px": float("inf")}
        ),
        "plate_key.json": edit(plate={**good["plate"], "colour": 1.0}),
        "extra_list.json": edit(extra=[1, 2]),
        "one_family.json": json.dumps(one_family),
        "negative_width.json": json.dumps(neg),
        "nan_stroke.json": nan_stroke,
        "binary.json": "\x00" * 64,
    }
    assert tuple(out) == DESIGN_VARIANTS
    return out


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder`` (not following links): its kind, size and
    content hash, so that a run that changes, adds or removes anything shows."""
    out: dict[str, tuple] = {}
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            p = Path(root) / name
            rel = str(p.relative_to(folder))
            st = p.lstat()
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir",)
            elif p.is_file() and st.st_size < (1 << 22):
                out[rel] = (
                    "file",
                    st.st_size,
                    hashlib.sha1(p.read_bytes()).hexdigest(),
                )
            else:
                out[rel] = ("other", st.st_size, st.st_mtime_ns)
    return out


def fuzz_settings(examples: int):
    """The readers' fuzz tests' hypothesis settings: ``examples`` derandomized
    examples (the same ones every run), no deadline."""
    from hypothesis import HealthCheck, settings

    return settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow],
    )


def hostile_numbers(max_abs: int, extra: list):
    """Numbers as hostile files hold them: any float (NaN and infinities too),
    integers up to ``max_abs`` in size, and the ``extra`` values."""
    from hypothesis import strategies as st

    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-max_abs, max_value=max_abs),
        st.sampled_from(extra),
    )
