"""study/ imports neither bpy nor addon/ nor the command line, not even late
(inside functions): rendering is injected (study.Renderer)."""

from __future__ import annotations

import ast
from pathlib import Path

import focalgrid.study

FORBIDDEN = ("bpy", "mathutils", "addon", "commands", "cli")


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            names += [mod] + [f"{mod}.{a.name}" for a in node.names]
    return names


def test_no_blender_no_addon_no_cli_anywhere_in_study():
    root = Path(focalgrid.study.__file__).parent
    files = sorted(root.rglob("*.py"))
    assert len(files) >= 10
    bad = [
        (p.relative_to(root).as_posix(), name)
        for p in files
        for name in _imports(p)
        if any(part in FORBIDDEN for part in name.split("."))
    ]
    assert bad == []


def test_public_names():
    for name in ("STAGES", "StudyConfig", "CameraSpec", "make_config", "run_study"):
        assert hasattr(focalgrid.study, name), name
