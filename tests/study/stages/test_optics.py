"""study/stages/optics.py: the real-optics stage (f-number sweep, lens distortion
rendered through the lens and estimated) with a synthetic renderer, its rows'
goals, its report section and figure, and its cache."""

from __future__ import annotations

import pytest

from focalgrid.study import CameraSpec, make_config
from focalgrid.study.report import optics_headline, optics_section
from focalgrid.study.stages.optics import (
    condition_label,
    conditions,
    optics_row,
    stage_optics,
)


class OpticsRenderer:
    """Only what the optics stage asks of a renderer."""

    def __init__(self, verify_optics):
        self.calls = []
        self._verify = verify_optics

    def verify_optics(self, cam, out_dir, **kw):
        self.calls.append(kw)
        return self._verify(cam, out_dir, **kw)


def _cfg(tmp_path, **kw):
    return make_config(
        tmp_path,
        quick=True,
        cameras=(CameraSpec("35 mm", 35.0, (640, 360)),),
        f_numbers=(2.8, 22.0),
        distortions=((-0.2, 0.05), (0.1, -0.025)),
        optics_trials=4,
        **kw,
    )


def test_the_full_configuration_has_the_issues_conditions(tmp_path):
    full = make_config(tmp_path)
    assert "optics" in full.stages
    assert full.f_numbers == (2.8, 5.6, 11.0, 22.0)
    assert [k1 for k1, _ in full.distortions] == [-0.2, -0.1, 0.1]
    labels = [condition_label(c) for c in conditions(full)]
    assert labels[0] == "f/2.8" and labels[-1] == "k1 +0.1, k2 -0.025"
    quick = make_config(tmp_path, quick=True)
    assert len(conditions(quick)) < len(conditions(full))
    assert quick.optics_trials < full.optics_trials


@pytest.mark.slow
def test_stage_measures_every_condition_and_caches_the_renders(tmp_path, verify_optics):
    cfg = _cfg(tmp_path)
    fake = OpticsRenderer(verify_optics)
    res = stage_optics(cfg, fake).to_dict()
    assert [c["f_number"] for c in fake.calls] == [2.8, 22.0, None, None]
    assert [c["k1"] for c in fake.calls] == [None, None, -0.2, 0.1]
    rows = res["rows"]
    assert [r["kind"] for r in rows] == ["dof", "dof", "distortion", "distortion"]
    for r in rows:
        fg = r["focalgrid"]
        assert fg["n"] + fg["failures"] == 4
        assert 0.0 <= fg["coverage"] <= 1.0 and fg["rms_px"] > 0
        assert abs(r["clean"]["error_pct"]) < 0.2
    # the depth of field's predicted blur is carried into the rows
    assert rows[0]["clean"]["blur_px"][0] > rows[1]["clean"]["blur_px"][0]
    assert "blur_px" not in rows[2]["clean"]
    for r in rows[2:]:
        assert r["clean"]["k1_estimated"] == pytest.approx(r["k1"], rel=0.05)
        assert r["k1_mean"] == pytest.approx(r["k1"], rel=0.05)
        assert r["k1_rms_error_pct"] > 0
    md = "\n".join(optics_section(res))
    assert md.count("| k1 ") == 2 and md.count("| f/") == 2
    # Again: every render and every trial from the cache.
    again = stage_optics(cfg, fake).to_dict()
    assert len(fake.calls) == 4 and again == res


def _row(kind="distortion", err_pct=0.01, inside=True, k1_err=1.0, inside_n=38, n=40):
    c = (
        {"kind": kind, "k1": -0.2, "k2": 0.05}
        if kind == "distortion"
        else {
            "kind": "dof",
            "f_number": 5.6,
        }
    )
    f_true = 1000.0
    res = {
        "true_focal_length_px": f_true,
        "focal_length_px": f_true * (1 + err_pct / 100),
        "std_px": 0.1,
        "ci95_px": [999.0, 1001.0] if inside else [1001.0, 1002.0],
        "inside": inside,
    }
    if kind == "distortion":
        res["lens_distortion"] = {
            "k1_estimated": -0.2 * (1 + k1_err / 100),
            "k1_std": 0.001,
            "k1_error_pct": k1_err,
        }
    recs = [
        {"ok": True, "err": 0.1, "std": 0.1, "inside": i < inside_n, "seconds": 0.1}
        for i in range(n)
    ]
    for r in recs:
        r["k1"] = -0.2
    return optics_row(c, res, {"focalgrid": recs})


def test_row_goals_fail_where_they_should():
    assert _row()["clean_pass"] and _row()["coverage_pass"]
    assert not _row(err_pct=0.06)["clean_pass"]
    assert not _row(inside=False)["clean_pass"]
    assert not _row(k1_err=6.0)["clean_pass"]
    assert _row(kind="dof", k1_err=60.0)["clean_pass"]  # no k1 for a sharp lens
    # coverage against 90-98 %, with the trials' own uncertainty (Wilson 95 %)
    assert _row(inside_n=40)["coverage_pass"]  # 40/40: consistent with 95 %
    assert not _row(inside_n=200, n=200)["coverage_pass"]  # 200/200: too wide
    assert _row(inside_n=192, n=200)["coverage_pass"]  # 96 %
    assert not _row(inside_n=170, n=200)["coverage_pass"]  # 85 %: too narrow
    assert not _row(inside_n=21, n=40)["coverage_pass"]  # 53 %: too narrow
    head = optics_headline(
        {
            "rows": [_row(), _row(k1_err=6.0)],
            "all_pass": False,
            "trials": 40,
            "noise": "noise 1%",
        }
    )
    assert head[0][3] == "no" and "largest k1 error 6.00 %" in head[0][2]
    assert head[1][3] == "yes"
