"""study/renders.py: the render cache, with a fake renderer (no Blender)."""

from __future__ import annotations

import json
from pathlib import Path

from focalgrid.study import make_config
from focalgrid.study.checkerboard import CheckerboardParams
from focalgrid.study.renders import render_checkerboard, render_grid


class FakeRenderer:
    """Writes an empty render.png and counts its calls."""

    def __init__(self):
        self.calls: list[tuple] = []

    def version(self) -> str | None:
        return "fake"

    def verify_camera(self, cam, out_dir: Path, *, samples: int) -> dict:
        raise AssertionError("not used here")

    def render_grid(self, cam, out_dir: Path, **kw) -> dict:
        self.calls.append(("grid", cam.label, kw))
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "render.png").write_bytes(b"")
        return {"render": str(out_dir / "render.png"), "f_true": 1.0}

    def render_checkerboard(
        self, cam, out_dir: Path, *, samples: int, board: CheckerboardParams
    ) -> dict:
        self.calls.append(("board", cam.label, board))
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "render.png").write_bytes(b"")
        return {"render": str(out_dir / "render.png"), "board": board.to_dict()}


def test_grid_render_cached_under_its_key(tmp_path):
    cfg = make_config(tmp_path, quick=True)
    fake = FakeRenderer()
    meta = render_grid(cfg, fake, cfg.cameras[0])
    assert meta["key"] == "870ec63594272e4c"  # the key before the restructuring
    assert list(meta)[:3] == ["key", "spec", "render"]
    assert fake.calls == [
        (
            "grid",
            "35 mm",
            {
                "samples": 16,
                "seed": 0,
                "alpha_deg": None,
                "beta_deg": None,
                "lines_per_family": None,
                "distance_mm": None,
                "tilt_deg": None,
            },
        )
    ]
    folder = cfg.cache_dir / meta["key"]
    as_json = json.loads(json.dumps(meta))  # (tuples become lists)
    assert json.loads((folder / "meta.json").read_text()) == as_json
    again = render_grid(cfg, fake, cfg.cameras[0])
    assert again == as_json and len(fake.calls) == 1  # from the cache
    tilted = render_grid(cfg, fake, cfg.cameras[0], tilt_deg=40.0)
    assert tilted["key"] == "18e6863ef6904172" and tilted["spec"]["tilt_deg"] == 40.0
    assert len(fake.calls) == 2


def test_missing_render_is_made_again(tmp_path):
    cfg = make_config(tmp_path, quick=True)
    fake = FakeRenderer()
    meta = render_grid(cfg, fake, cfg.cameras[0], seed=1)
    Path(meta["render"]).unlink()
    render_grid(cfg, fake, cfg.cameras[0], seed=1)
    assert len(fake.calls) == 2


def test_checkerboard_render_key(tmp_path):
    cfg = make_config(tmp_path, quick=True)
    fake = FakeRenderer()
    meta = render_checkerboard(
        cfg, fake, cfg.cameras[0], width_mm=300.0004, tilt_deg=40.0
    )
    assert meta["key"] == "bba4a7edfe100a98"  # ("kind": "checkerboard")
    assert fake.calls[0][2] == CheckerboardParams(width_mm=300.0, tilt_deg=40.0)
