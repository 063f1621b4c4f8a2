"""EEVEE's engine id per Blender version (addon/render.py, cli/verify.py).

EEVEE is ``BLENDER_EEVEE_NEXT`` in Blender 4.2-4.5 and ``BLENDER_EEVEE`` in 5.x. The
add-on, its panel and ``focalgrid verify --engine`` name it once (``EEVEE``, or
either id) and set the running Blender's id. Run under each bpy venv
(``./scripts/test --bpy 4.5.18``) the ``blender`` tests check that Blender itself
takes the id.
"""

from __future__ import annotations

import argparse

import pytest


def _render():
    from focalgrid.addon import render

    return render


@pytest.mark.parametrize(
    ("version", "eevee"),
    [
        ((4, 2, 0), "BLENDER_EEVEE_NEXT"),
        ((4, 5, 18), "BLENDER_EEVEE_NEXT"),
        ((5, 0, 1), "BLENDER_EEVEE"),
        ((5, 3, 1), "BLENDER_EEVEE"),
    ],
)
def test_engine_id_per_version(version, eevee):
    render = _render()
    assert render.engine_id(render.Engine.EEVEE, version) == eevee
    assert render.engine_id("CYCLES", version) == "CYCLES"
    assert render.engine_id("WORKBENCH", version) == "BLENDER_WORKBENCH"


def test_every_spelling_names_one_engine():
    render = _render()
    E = render.Engine
    for text, want in [
        ("CYCLES", E.CYCLES),
        ("cycles", E.CYCLES),
        ("EEVEE", E.EEVEE),
        ("eevee", E.EEVEE),
        ("BLENDER_EEVEE", E.EEVEE),
        ("BLENDER_EEVEE_NEXT", E.EEVEE),
        ("WORKBENCH", E.WORKBENCH),
        ("BLENDER_WORKBENCH", E.WORKBENCH),
    ]:
        assert E(text) is want, text
    with pytest.raises(ValueError):
        E("OPENGL")


def test_cli_engine_names_are_the_add_ons():
    """The parser's table (it may not import bpy) says what the add-on's does."""
    from focalgrid.cli import verify as cmd

    render = _render()
    assert set(cmd.ENGINE_NAMES) == set(render.ENGINE_ALIASES)
    for text, name in cmd.ENGINE_NAMES.items():
        assert render.Engine(name) is render.ENGINE_ALIASES[text]


@pytest.mark.parametrize(
    ("given", "parsed"),
    [
        ("EEVEE", "BLENDER_EEVEE"),
        ("eevee", "BLENDER_EEVEE"),
        ("BLENDER_EEVEE_NEXT", "BLENDER_EEVEE"),
        ("BLENDER_EEVEE", "BLENDER_EEVEE"),
        ("Workbench", "BLENDER_WORKBENCH"),
        ("CYCLES", "CYCLES"),
    ],
)
def test_verify_engine_option_takes_old_and_new_spellings(given, parsed):
    from focalgrid.cli import verify as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    args = parser.parse_args(["--engine", given])
    assert args.engine == parsed
    # what is forwarded to a Blender binary or the installed copy parses the same
    assert parser.parse_args(cmd.script_argv(args)).engine == parsed


def test_verify_engine_option_refuses_others(capsys):
    from focalgrid.cli import main

    assert main(["verify", "--engine", "OPENGL"]) == 2
    err = capsys.readouterr().err
    assert "--engine" in err and "'OPENGL' is not an engine" in err
    assert err.strip().splitlines()[-1].startswith("focalgrid verify: error:")


@pytest.mark.blender
@pytest.mark.parametrize("engine", ["CYCLES", "EEVEE", "WORKBENCH"])
def test_this_blender_takes_the_id(engine):
    """The id engine_id gives is one this Blender has (assigning another raises)."""
    import bpy

    render = _render()
    scene = bpy.context.scene
    scene.render.engine = render.engine_id(engine)
    assert scene.render.engine == render.engine_id(engine)
    other = "BLENDER_EEVEE" if bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    with pytest.raises(TypeError):
        scene.render.engine = other


@pytest.mark.blender
def test_configure_render_sets_eevee_in_this_blender():
    import bpy

    render = _render()
    scene = bpy.context.scene
    render.configure_render(scene, render.RenderParams(engine="EEVEE", samples=3))
    assert scene.render.engine == render.engine_id(render.Engine.EEVEE)
    assert scene.eevee.taa_render_samples == 3
    render.configure_render(scene, render.RenderParams(engine="BLENDER_EEVEE_NEXT"))
    assert scene.render.engine == render.engine_id(render.Engine.EEVEE)
