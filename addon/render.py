"""Render settings and rendering the scene camera's view to a file."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import bpy

from ..calib.core import InputError


class Engine(StrEnum):
    """Render engines. Cycles is the dependable one: Workbench and EEVEE need an
    OpenGL context (software EGL when headless).

    The values are the add-on's own names (Blender 5's engine ids), the same in
    every Blender version; :func:`engine_id` gives the id the running Blender uses
    (EEVEE is ``BLENDER_EEVEE_NEXT`` in 4.2-4.5). ``Engine("EEVEE")``,
    ``Engine("BLENDER_EEVEE_NEXT")``, ``Engine("workbench")`` ... are accepted too.
    """

    CYCLES = "CYCLES"
    EEVEE = "BLENDER_EEVEE"
    WORKBENCH = "BLENDER_WORKBENCH"

    @classmethod
    def _missing_(cls, value: object) -> Engine | None:
        if isinstance(value, str):
            return ENGINE_ALIASES.get(value.strip().upper())
        return None


#: Every spelling :class:`Engine` accepts (upper case) and what it means.
ENGINE_ALIASES: dict[str, Engine] = {
    "CYCLES": Engine.CYCLES,
    "EEVEE": Engine.EEVEE,
    "BLENDER_EEVEE": Engine.EEVEE,
    "BLENDER_EEVEE_NEXT": Engine.EEVEE,
    "WORKBENCH": Engine.WORKBENCH,
    "BLENDER_WORKBENCH": Engine.WORKBENCH,
}


def engine_id(engine: Engine | str, version: tuple[int, ...] | None = None) -> str:
    """The ``RenderSettings.engine`` id of ``engine`` in a Blender version.

    EEVEE Next replaced EEVEE in Blender 4.2 under the id ``BLENDER_EEVEE_NEXT``;
    Blender 5.0 renamed it back to ``BLENDER_EEVEE``. Cycles and Workbench keep
    their ids.

    Args:
        engine (Engine | str): an engine, in any spelling :class:`Engine` takes.
        version (tuple[int, ...] | None): Blender's version; the running one
            (``bpy.app.version``) when None.

    Returns:
        str: the engine id to assign to ``scene.render.engine``.
    """
    engine = Engine(engine)
    if version is None:
        version = tuple(bpy.app.version)
    if engine is Engine.EEVEE and (4, 2) <= tuple(version[:2]) < (5, 0):
        return "BLENDER_EEVEE_NEXT"
    return engine.value


@dataclass(frozen=True)
class RenderParams:
    """How to render the verification image.

    Args:
        engine (Engine): render engine. Defaults to Cycles.
        samples (int): Cycles samples per pixel. Defaults to 32.
        denoise (bool): Cycles denoising (off: it can shift thin edges).
            Defaults to False.
        seed (int): Cycles sampling seed. Defaults to 0.
        threads (int): render threads, 0 = automatic. Defaults to 0.
    """

    engine: Engine = Engine.CYCLES
    samples: int = 32
    denoise: bool = False
    seed: int = 0
    threads: int = 0


def configure_render(scene: bpy.types.Scene, params: RenderParams) -> None:
    """Apply ``params`` and the fixed output settings to ``scene``.

    The output is an 8-bit RGB PNG with the 'Standard' view transform (no AgX /
    Filmic tone curve), so the emissive plate's grey level is predictable.
    """
    if params.samples < 1:
        raise InputError(f"samples must be at least 1, got {params.samples}")
    r = scene.render
    engine = Engine(params.engine)
    r.engine = engine_id(engine)
    r.use_border = False
    r.use_compositing = False
    r.use_sequencer = False
    r.film_transparent = False
    r.use_motion_blur = False
    if params.threads > 0:
        r.threads_mode = "FIXED"
        r.threads = params.threads
    else:
        r.threads_mode = "AUTO"
    img = r.image_settings
    img.file_format = "PNG"
    img.color_mode = "RGB"
    img.color_depth = "8"
    vs = scene.view_settings
    vs.view_transform = "Standard"
    vs.look = "None"
    vs.exposure = 0.0
    vs.gamma = 1.0
    if engine is Engine.CYCLES:
        c = scene.cycles
        c.device = "CPU"
        c.samples = int(params.samples)
        c.use_adaptive_sampling = False
        c.use_denoising = bool(params.denoise)
        c.seed = int(params.seed)
        c.use_animated_seed = False
        # Emission-lit pattern: one diffuse bounce is plenty.
        c.max_bounces = 2
        c.diffuse_bounces = 1
        c.glossy_bounces = 1
        c.transmission_bounces = 0
        c.volume_bounces = 0
        c.transparent_max_bounces = 2
        c.caustics_reflective = False
        c.caustics_refractive = False
    elif engine is Engine.EEVEE:
        scene.eevee.taa_render_samples = int(params.samples)


def render_to_file(scene: bpy.types.Scene, path: str | Path) -> Path:
    """Render ``scene`` from its camera and write the image to ``path``.

    Returns:
        Path: the written file.

    Raises:
        InputError: the scene has no camera, or the render wrote no file.
    """
    if scene.camera is None:
        raise InputError("the scene has no camera to render from")
    path = Path(path).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    old = scene.render.filepath, scene.render.use_file_extension
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    try:
        bpy.ops.render.render(write_still=True, scene=scene.name)
    finally:
        scene.render.filepath, scene.render.use_file_extension = old
    if not path.is_file():
        raise InputError(f"the render did not write {path}")
    return path
