"""The study's renders, cached under ``<cache>/<config_key(spec)>/meta.json``; a
:class:`study.renderer.Renderer` makes the missing ones."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from ..calib.core import read_json
from .cache import config_key, write_json
from .checkerboard import CheckerboardParams
from .config import CameraSpec, StudyConfig
from .renderer import Renderer


def render_grid(
    cfg: StudyConfig,
    renderer: Renderer,
    cam: CameraSpec,
    *,
    alpha_deg: float | None = None,
    beta_deg: float | None = None,
    lines_per_family: int | None = None,
    distance_mm: float | None = None,
    seed: int = 0,
    tilt_deg: float | None = None,
    print_error: dict | None = None,
) -> dict:
    """Render (or find in the cache) the focalgrid rig for one camera and pattern.

    With ``tilt_deg`` the pattern designed for (α, β, N, distance) is kept as it
    is (the same plate, strokes and distance) and only turned about its tilt axis
    to ``tilt_deg``: the paper's setting of a fixed pattern (fixed r, d, l) seen at
    another inclination. It may then underfill the frame or run out of it; the
    light box is left out. With ``print_error`` (a mis-made print,
    ``calib.pattern.PrintError.to_dict()``; None or the exact print: the design)
    the renderer moves the strokes by it.

    Returns:
        dict: ``key``, ``spec``, then :meth:`Renderer.render_grid`'s entries
        (``render``, ``design``, ``f_true``, ``principal_point``, ``alpha_deg``,
        ``beta_deg``, ``lines_per_family``, ``distance_mm``, ``plate_mm``,
        ``render_seconds``).
    """
    spec = {
        "kind": "grid",
        "camera": asdict(cam),
        "samples": cfg.samples,
        "alpha_deg": alpha_deg,
        "beta_deg": beta_deg,
        "lines": lines_per_family,
        "distance_mm": distance_mm,
        "seed": seed,
    }
    if tilt_deg is not None:
        spec["tilt_deg"] = tilt_deg
    extra = {}
    if print_error:
        from ..calib.pattern import PrintError

        if not PrintError.from_dict(print_error).is_exact:
            spec["print_error"] = extra["print_error"] = dict(print_error)
    key = config_key(spec)
    folder = cfg.cache_dir / key
    meta = read_json(folder / "meta.json")
    if meta and Path(meta["render"]).is_file():
        return meta
    made = renderer.render_grid(
        cam,
        folder,
        samples=cfg.samples,
        seed=seed,
        alpha_deg=alpha_deg,
        beta_deg=beta_deg,
        lines_per_family=lines_per_family,
        distance_mm=distance_mm,
        tilt_deg=tilt_deg,
        **extra,
    )
    meta = {"key": key, "spec": spec, **made}
    write_json(folder / "meta.json", meta)
    return meta


def render_optics(
    cfg: StudyConfig,
    renderer: Renderer,
    cam: CameraSpec,
    *,
    f_number: float | None,
    k1: float | None,
    k2: float = 0.0,
) -> tuple[dict, dict]:
    """Render and verify (or find in the cache) the optimal rig through a real
    lens: depth of field at ``f_number`` (focused at the design's balanced
    focus) and/or radial distortion (k1, k2; estimated by the calibrator).

    Returns:
        tuple[dict, dict]: the grid entry for :func:`study.trials.run_trials`
        (``key``, ``spec``, ``render``, ``f_true``, ``principal_point``,
        ``alpha_deg``, ``estimate_distortion``) and the verification result
        (:meth:`Renderer.verify_optics`).
    """
    spec = {
        "kind": "optics",
        "camera": asdict(cam),
        "samples": cfg.samples,
        "f_number": f_number,
        "k1": k1,
        "k2": k2 if k1 is not None else None,
    }
    key = config_key(spec)
    folder = cfg.cache_dir / key
    meta = read_json(folder / "meta.json")
    if not (meta and Path(meta["render"]).is_file()):
        res = renderer.verify_optics(
            cam, folder, samples=cfg.samples, f_number=f_number, k1=k1, k2=k2
        )
        meta = {
            "key": key,
            "spec": spec,
            "render": res["render"],
            "f_true": res["true_focal_length_px"],
            "principal_point": res["principal_point_px"],
            "alpha_deg": res["alpha_deg"],
            "estimate_distortion": None if k1 is None else "k1k2",
            "verification": res,
        }
        write_json(folder / "meta.json", meta)
    grid = {k: v for k, v in meta.items() if k != "verification"}
    return grid, meta["verification"]


def render_checkerboard(
    cfg: StudyConfig,
    renderer: Renderer,
    cam: CameraSpec,
    *,
    width_mm: float,
    tilt_deg: float,
) -> dict:
    """Render (or find in the cache) the checkerboard for the OpenCV baseline.

    Args:
        cfg (StudyConfig): the study.
        renderer (Renderer): makes a missing render.
        cam (CameraSpec): the camera.
        width_mm (float): the board's outer width (rounded to µm).
        tilt_deg (float): its tilt.

    Returns:
        dict: ``key``, ``spec``, ``render``, ``f_true``, ``principal_point``,
        ``square_mm``, ``distance_mm``, ``board`` (CheckerboardParams as a dict),
        ``render_seconds``.
    """
    params = CheckerboardParams(width_mm=round(float(width_mm), 3), tilt_deg=tilt_deg)
    spec = {
        "kind": "checkerboard",
        "camera": asdict(cam),
        "samples": cfg.samples,
        "board": params.to_dict(),
    }
    key = config_key(spec)
    folder = cfg.cache_dir / key
    meta = read_json(folder / "meta.json")
    if meta and Path(meta["render"]).is_file():
        return meta
    made = renderer.render_checkerboard(cam, folder, samples=cfg.samples, board=params)
    meta = {"key": key, "spec": spec, **made}
    write_json(folder / "meta.json", meta)
    return meta
