#!/usr/bin/env python3
"""Install a built focalgrid extension zip into a throw-away Blender and drive it.

Does what *Install from Disk* does, in a fresh temporary user resource folder
(``BLENDER_USER_RESOURCES``, which must be set before ``import bpy`` — hence a
separate process): install the zip into the ``user_default`` repository with
``extensions.package_install_files(enable_on_install=True)``, check that the add-on
``bl_ext.user_default.focalgrid`` is enabled and its operators are registered, drive
the operators from the installed copy, then disable and uninstall it and check that
nothing is left behind.

Run it with ``python -S`` so that the development venv's site-packages (which has
opencv, build123d, the editable ``focalgrid`` ...) is NOT on ``sys.path``: the script
then puts only what Blender itself ships (bpy, numpy, requests, ...; symlinked from
the venv into a temporary folder) on the path, like a real Blender. A missing wheel
or an absolute ``import focalgrid`` in the add-on then fails here instead of being
hidden by the venv. Without ``-S`` it refuses to run unless ``--allow-site`` is given.

The last line of standard output is a JSON summary (``{"ok": bool, "steps": {...}}``)
that tests/scripts/test_check_extension_install.py asserts on. Exit status 0 if every
step passed.

Usage::

    python -S scripts/check_extension_install.py dist/focalgrid-0.1.0-linux_x64.zip \
        --work-dir /tmp/fg-check [--frame 480x270 --samples 16]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import shutil
import sys
import sysconfig
import time
import traceback
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

if "build_extension" not in sys.modules:  # run as a script: import its sibling
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_extension import canonical_name

EXT_ID = "focalgrid"
REPO = "user_default"
ADDON_MODULE = f"bl_ext.{REPO}.{EXT_ID}"
#: Modules that must come from the extension's own wheels, not from anywhere else.
BUNDLED_MODULES = ("cv2", "build123d", "scipy", "OCP", "matplotlib")


def default_site_packages() -> Path:
    """Return the site-packages of the venv running this script.

    Under ``python -S`` ``sys.prefix`` is the base interpreter's (``site`` sets the
    venv prefix), so the venv is found from ``sys.executable``'s ``pyvenv.cfg``.
    """
    venv = Path(sys.executable).parent.parent
    if (venv / "pyvenv.cfg").is_file():
        v = sys.version_info
        return venv / "lib" / f"python{v[0]}.{v[1]}" / "site-packages"
    return Path(sysconfig.get_paths()["purelib"])


def _requirement_names(dist: metadata.Distribution) -> list[str]:
    """Names of ``dist``'s unconditional (non-extra) requirements."""
    names = []
    for req in dist.requires or []:
        if "extra ==" in req.replace("extra==", "extra =="):
            continue
        names.append(canonical_name(re.split(r"[<>=!~;\[( ]", req, maxsplit=1)[0]))
    return names


def blender_python_closure(purelib: Path) -> set[str]:
    """Return bpy and everything it requires, transitively (canonical names).

    This is what Blender ships in its own Python (bpy-as-a-module declares it as
    requirements); :data:`build_extension.BLENDER_SHIPPED` must be a subset.
    """
    dists = {
        canonical_name(d.metadata["Name"]): d
        for d in metadata.distributions(path=[str(purelib)])
    }
    seen: set[str] = set()
    todo = ["bpy"]
    while todo:
        name = todo.pop()
        if name in seen or name not in dists:
            continue
        seen.add(name)
        todo.extend(_requirement_names(dists[name]))
    return seen


def make_blender_site(dest: Path, purelib: Path) -> list[str]:
    """Symlink bpy and the distributions it requires into ``dest``.

    Args:
        dest: Empty folder to fill; it is put on ``sys.path`` afterwards.
        purelib: The site-packages holding bpy (the development venv's).

    Returns:
        The top-level names linked.
    """
    wanted = blender_python_closure(purelib)
    dest.mkdir(parents=True, exist_ok=True)
    linked = []
    for dist in metadata.distributions(path=[str(purelib)]):
        if canonical_name(dist.metadata["Name"]) not in wanted:
            continue
        tops = {Path(f).parts[0] for f in (dist.files or [])}
        for top in sorted(tops - {"..", ".", "__pycache__"}):
            src = purelib / top
            if src.exists() and not (dest / top).exists():
                (dest / top).symlink_to(src)
                linked.append(top)
    return sorted(linked)


# --- driving the operators of the installed copy ----------------------------------

#: Test camera: a small frame keeps render_verify within seconds.
LENS_MM = 35.0
SENSOR_WIDTH_MM = 36.0
#: Fabrication formats to export (all the operator offers).
EXPORT_FORMATS = ("step", "stl", "3mf", "svg", "dxf", "pdf")
_EXT_OF_FORMAT = {"step": ".step", "stl": ".stl", "3mf": ".3mf", "svg": ".svg"}
_EXT_OF_FORMAT |= {"dxf": ".dxf", "pdf": ".pdf"}


def _blender_matrix_from_design(T_mm):
    """A design transform (4x4, mm) as Blender expects it: translation in metres.

    (For the camera the caller also turns the design's OpenCV camera frame into
    Blender's, y up and looking along -z.)
    """
    import numpy as np  # Blender's; importable only after the path is set

    M = np.array(T_mm, dtype=float).reshape(4, 4).copy()
    M[:3, 3] *= 1e-3
    return M


def _rig_inventory(bpy) -> dict[str, list[str]]:
    """Names of every data-block of the kinds the rig builder creates."""
    kinds = ("objects", "meshes", "materials", "collections", "worlds", "cameras")
    return {k: sorted(b.name for b in getattr(bpy.data, k)) for k in kinds}


def step_generate(bpy, ids, width: int, height: int) -> dict:
    """Set up the test camera, run generate_rig, check objects, sizes and pose."""
    import numpy as np  # Blender's; importable only after the path is set
    from mathutils import Vector

    scene = bpy.context.scene
    p = scene.focalgrid
    p.use_scene_camera = False
    p.lens_mm, p.sensor_width_mm = LENS_MM, SENSOR_WIDTH_MM
    p.resolution_x, p.resolution_y = width, height
    p.light_box = True
    res = bpy.ops.focalgrid.generate_rig()
    if res != {"FINISHED"}:
        raise AssertionError(f"generate_rig returned {res}")
    coll = bpy.data.collections.get(ids.RIG_COLLECTION)
    if coll is None:
        raise AssertionError(f"no collection {ids.RIG_COLLECTION!r}")
    design = json.loads(coll[ids.DESIGN_PROP])
    names = sorted(o.name for o in coll.all_objects)
    for name in (ids.OBJ_PLATE, ids.OBJ_STROKES, ids.OBJ_LIGHT_BOX):
        if name not in names:
            raise AssertionError(f"{name!r} not in the rig collection: {names}")

    # The design is for the camera we set up.
    f_true = LENS_MM / SENSOR_WIDTH_MM * width
    cam = design["camera"]
    if (cam["width_px"], cam["height_px"]) != (width, height):
        raise AssertionError(f"design frame {cam['width_px']}x{cam['height_px']}")
    if abs(cam["focal_length_px"] - f_true) > 1e-6 * f_true:
        raise AssertionError(f"design f {cam['focal_length_px']} != {f_true}")

    # Plate size and placement.
    plate = bpy.data.objects[ids.OBJ_PLATE]
    pl = design["plate"]
    want = 1e-3 * np.array(
        [
            pl["x_max_mm"] - pl["x_min_mm"],
            pl["y_max_mm"] - pl["y_min_mm"],
            pl["thickness_mm"],
        ]
    )
    got = np.array(plate.dimensions)
    if not np.allclose(got, want, rtol=1e-5, atol=1e-7):
        raise AssertionError(f"plate dimensions {got} m, design {want} m")
    M_plate = np.array(plate.matrix_world)
    if not np.allclose(
        M_plate, _blender_matrix_from_design(design["T_world_plate"]), atol=1e-6
    ):
        raise AssertionError(f"plate matrix_world {M_plate} != design T_world_plate")

    # Light box: a wedge on the table, front face at world y = 0, centred in x.
    box = bpy.data.objects[ids.OBJ_LIGHT_BOX]
    lb = design["light_box"]
    corners = np.array([box.matrix_world @ Vector(c) for c in box.bound_box])
    lo, hi = corners.min(axis=0) * 1e3, corners.max(axis=0) * 1e3  # mm
    want_lo = np.array([-lb["width_mm"] / 2, 0.0, 0.0])
    top = max(lb["front_height_mm"], lb["back_height_mm"])
    want_hi = np.array([lb["width_mm"] / 2, lb["depth_mm"], top])
    if not (
        np.allclose(lo, want_lo, atol=1e-3) and np.allclose(hi, want_hi, atol=1e-3)
    ):
        raise AssertionError(
            f"light box spans {lo}..{hi} mm, design {want_lo}..{want_hi} mm"
        )

    # One quad per stroke.
    n_strokes = sum(len(f["strokes"]) for f in design["families"])
    n_polys = len(bpy.data.objects[ids.OBJ_STROKES].data.polygons)
    if n_polys != n_strokes:
        raise AssertionError(f"{n_polys} stroke polygons, design has {n_strokes}")

    # Camera pose: T_world_cam in OpenCV's camera frame = Blender's turned 180° about x.
    M_cam = np.array(scene.camera.matrix_world)
    want_cam = _blender_matrix_from_design(design["T_world_cam"]) @ np.diag(
        [1.0, -1.0, -1.0, 1.0]
    )
    if not np.allclose(M_cam, want_cam, atol=1e-6):
        raise AssertionError(f"camera matrix_world {M_cam} != design pose {want_cam}")
    # The camera looks at the plate origin: it lies on the optical axis, in front.
    origin_cam = np.linalg.inv(want_cam) @ M_plate[:, 3]  # Blender camera frame, m
    dist = -origin_cam[2]
    if not (dist > 0 and np.hypot(origin_cam[0], origin_cam[1]) < 1e-6 * max(dist, 1)):
        raise AssertionError(f"plate origin in camera frame {origin_cam[:3]}")
    if abs(dist * 1e3 - design["distance_mm"]) > 1e-3:
        raise AssertionError(f"distance {dist * 1e3} mm != {design['distance_mm']}")
    return {
        "objects": names,
        "lines_per_family": design["lines_per_family"],
        "strokes": n_strokes,
        "plate_m": [round(float(v), 6) for v in got],
        "light_box_mm": [round(float(v), 3) for v in hi - lo],
        "distance_mm": round(float(design["distance_mm"]), 3),
        "inventory": _rig_inventory(bpy),
    }


def step_generate_again(bpy, ids, before: dict) -> dict:
    """Run generate_rig again; the data-blocks must be exactly the same set."""
    res = bpy.ops.focalgrid.generate_rig()
    if res != {"FINISHED"}:
        raise AssertionError(f"generate_rig returned {res}")
    after = _rig_inventory(bpy)
    diff = {
        k: {
            "new": sorted(set(after[k]) - set(before[k])),
            "gone": sorted(set(before[k]) - set(after[k])),
        }
        for k in after
        if after[k] != before[k]
    }
    if diff:
        raise AssertionError(f"second generate changed the data-blocks: {diff}")
    tagged = [
        b.name
        for k in ("objects", "meshes", "materials", "collections")
        for b in getattr(bpy.data, k)
        if b.get(ids.TAG)
    ]
    return {"tagged": len(tagged)}


def step_render_verify(bpy, out_dir: Path, samples: int, width: int) -> dict:
    """render_verify at a small frame: recovered f vs the truth and the interval."""
    p = bpy.context.scene.focalgrid
    p.engine = "CYCLES"
    p.samples = samples
    p.output_dir = str(out_dir / "verify") + os.sep
    res = bpy.ops.focalgrid.render_verify()
    if res != {"FINISHED"}:
        raise AssertionError(f"render_verify returned {res}: {p.result_message}")
    if not p.has_result:
        raise AssertionError(f"no result: {p.result_message}")
    f_true = LENS_MM / SENSOR_WIDTH_MM * width
    result = {
        "f_true_px": p.result_true_f_px,
        "f_px": p.result_f_px,
        "std_px": p.result_std_px,
        "ci_px": [p.result_ci_low_px, p.result_ci_high_px],
        "inside": p.result_inside,
        "message": p.result_message,
        "files": sorted(f.name for f in (out_dir / "verify").iterdir()),
    }
    if abs(p.result_true_f_px - f_true) > 1e-6 * f_true:
        raise AssertionError(f"true f {p.result_true_f_px} != {f_true}")
    lo, hi = p.result_ci_low_px, p.result_ci_high_px
    if not (lo < p.result_f_px < hi):
        raise AssertionError(
            f"recovered f {p.result_f_px} outside its interval {lo, hi}"
        )
    if not (lo <= f_true <= hi) or not p.result_inside:
        raise AssertionError(f"true f {f_true} outside the interval {lo, hi}: {result}")
    if abs(p.result_f_px - f_true) > 0.05 * f_true:
        raise AssertionError(f"recovered f {p.result_f_px} is > 5 % off {f_true}")
    if "render.png" not in result["files"]:
        raise AssertionError(f"no render.png in {result['files']}")
    return result


def step_calibrate_image(bpy, out_dir: Path, width: int) -> dict:
    """calibrate_image on render_verify's render (no camera change requested)."""
    p = bpy.context.scene.focalgrid
    lens_before = bpy.context.scene.camera.data.lens
    render = out_dir / "verify" / "render.png"
    res = bpy.ops.focalgrid.calibrate_image(filepath=str(render), match_camera=False)
    if res != {"FINISHED"}:
        raise AssertionError(f"calibrate_image returned {res}: {p.result_message}")
    if not p.has_result:
        raise AssertionError(f"no result: {p.result_message}")
    f_true = LENS_MM / SENSOR_WIDTH_MM * width
    if abs(p.result_f_px - f_true) > 0.05 * f_true:
        raise AssertionError(f"recovered f {p.result_f_px} is > 5 % off {f_true}")
    if bpy.context.scene.camera.data.lens != lens_before:
        raise AssertionError("the camera lens changed although match_camera=False")
    return {
        "f_px": p.result_f_px,
        "std_px": p.result_std_px,
        "message": p.result_message,
    }


def step_export(bpy, out_dir: Path) -> dict:
    """export_fabrication of every format into a fresh folder; files must exist."""
    target = out_dir / "fabrication"
    target.mkdir()
    res = bpy.ops.focalgrid.export_fabrication(
        directory=str(target) + os.sep, formats=set(EXPORT_FORMATS)
    )
    if res != {"FINISHED"}:
        raise AssertionError(f"export_fabrication returned {res}")
    files = sorted(f for f in target.rglob("*") if f.is_file())
    empty = [f.name for f in files if f.stat().st_size == 0]
    if empty:
        raise AssertionError(f"empty files: {empty}")
    suffixes = {f.suffix.lower() for f in files}
    missing = [fmt for fmt in EXPORT_FORMATS if _EXT_OF_FORMAT[fmt] not in suffixes]
    if missing:
        raise AssertionError(f"no file for {missing}; wrote {[f.name for f in files]}")
    return {"files": [str(f.relative_to(target)) for f in files]}


def _run_cli(execute, argv: list[str]) -> tuple[int, str]:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = execute(argv)
    return rc, buf.getvalue()


def step_cli_command(commands: dict, out_dir: Path, frame: str, samples: int) -> dict:
    """``blender -c focalgrid verify ...`` and ``... calibrate ...``: the callback
    the installed extension registered with bpy.utils.register_cli_command, called
    with the arguments Blender would hand it."""
    if "focalgrid" not in commands:
        raise AssertionError(f"no `focalgrid` CLI command registered: {commands}")
    execute = commands["focalgrid"]
    out = out_dir / "cli_verify"
    argv = ["verify", "--resolution", frame, "--samples", str(samples)]
    rc_verify, text = _run_cli(execute, [*argv, "--out", str(out)])
    if rc_verify not in (0, 1) or "verdict" not in text:
        raise AssertionError(f"verify exited {rc_verify}: {text[-2000:]}")
    result = json.loads((out / "result.json").read_text())
    if rc_verify != (0 if result["inside"] else 1):
        raise AssertionError(f"verify exit {rc_verify} but inside={result['inside']}")
    render = out / "render.png"
    pp = ",".join(repr(v) for v in result["principal_point_px"])
    rc_cal, cal_text = _run_cli(
        execute, ["calibrate", str(render), "--principal-point", pp, "--json"]
    )
    if rc_cal != 0:
        raise AssertionError(f"calibrate exited {rc_cal}: {cal_text[-2000:]}")
    calibration = json.loads(cal_text[cal_text.index("{") :])
    rc_bad, _ = _run_cli(execute, ["calibrate", str(out_dir / "missing.png")])
    if rc_bad != 2:
        raise AssertionError(f"calibrate of a missing file exited {rc_bad}, not 2")
    return {
        "verify_exit": rc_verify,
        "verify_text": text,
        "verify_result": result,
        "render": str(render),
        "principal_point": pp,
        "calibrate_exit": rc_cal,
        "calibrate_f_px": calibration["focal_length_px"],
        "calibrate_json": calibration,
        "bad_input_exit": rc_bad,
    }


def block_network(attempts: list[str]) -> None:
    """Make every outgoing network connection fail (and record it in ``attempts``).

    The extension must work offline right after installation; anything that tries
    to download at run time shows up in the summary and fails the check. Local
    (AF_UNIX) sockets still work.
    """
    import socket

    def refuse(what: str, address) -> None:
        attempts.append(f"{what} {address!r}")
        raise OSError(f"network access is blocked in this check ({what} {address!r})")

    real_connect = socket.socket.connect
    real_connect_ex = socket.socket.connect_ex

    def connect(self, address):
        if self.family == getattr(socket, "AF_UNIX", None):
            return real_connect(self, address)
        return refuse("connect", address)

    def connect_ex(self, address):
        if self.family == getattr(socket, "AF_UNIX", None):
            return real_connect_ex(self, address)
        return refuse("connect_ex", address)

    def getaddrinfo(host, *args, **kwargs):
        return refuse("getaddrinfo", host)

    socket.socket.connect = connect
    socket.socket.connect_ex = connect_ex
    socket.getaddrinfo = getaddrinfo


class Checker:
    """Runs named steps, records their results and timings for the JSON summary."""

    def __init__(self) -> None:
        self.steps: dict[str, dict] = {}

    def step(self, name: str, fn: Callable[[], dict | None]) -> dict | None:
        """Run ``fn``; record ``{"ok", "seconds", **result}`` or the error."""
        t0 = time.monotonic()
        print(f"[check] {name} ...", file=sys.stderr, flush=True)
        try:
            result = fn() or {}
            entry = {"ok": True, **result}
        except Exception as exc:
            traceback.print_exc()
            entry = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
            result = None
        entry["seconds"] = round(time.monotonic() - t0, 2)
        self.steps[name] = entry
        status = "ok" if entry["ok"] else f"FAILED: {entry['error']}"
        print(f"[check] {name}: {status} ({entry['seconds']} s)", file=sys.stderr)
        return result

    @property
    def ok(self) -> bool:
        """Whether every recorded step passed."""
        return all(s["ok"] for s in self.steps.values())


def _under(path: str | None, root: Path) -> bool:
    if not path:
        return False
    try:
        Path(path).resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("zip", type=Path, help="extension zip built for this platform")
    parser.add_argument("--work-dir", type=Path, required=True, help="scratch folder")
    parser.add_argument("--frame", default="480x270", help="render_verify frame WxH")
    parser.add_argument("--samples", type=int, default=16, help="Cycles samples")
    parser.add_argument(
        "--site-packages",
        type=Path,
        default=None,
        help="site-packages holding bpy (default: this venv's)",
    )
    parser.add_argument(
        "--allow-network",
        action="store_true",
        help="do not block network connections (by default any attempt fails)",
    )
    parser.add_argument(
        "--allow-site",
        action="store_true",
        help="run even though site-packages is on sys.path (weaker check)",
    )
    args = parser.parse_args(argv)

    if sys.flags.no_site == 0 and not args.allow_site:
        print("run with `python -S` (see --help)", file=sys.stderr)
        return 2
    work = args.work_dir.resolve()
    if work.exists():
        shutil.rmtree(work)
    user_res = work / "user_resources"
    user_res.mkdir(parents=True)
    out_dir = work / "out"
    out_dir.mkdir()
    if sys.flags.no_site:
        purelib = (args.site_packages or default_site_packages()).resolve()
        linked = make_blender_site(work / "blender_site", purelib)
        sys.path.insert(0, str(work / "blender_site"))
    else:
        linked = []
    # Must be set before `import bpy`.
    os.environ["BLENDER_USER_RESOURCES"] = str(user_res)
    network_attempts: list[str] = []
    if not args.allow_network:
        block_network(network_attempts)

    check = Checker()
    summary: dict = {
        "zip": str(args.zip),
        "blender_site": linked,
        "network_attempts": network_attempts,
    }
    state: dict = {}

    def import_bpy() -> dict:
        import bpy

        state["bpy"] = bpy
        return {"version": bpy.app.version_string}

    if check.step("import_bpy", import_bpy) is None:
        return finish(check, summary)
    bpy = state["bpy"]
    # `blender -c ID ...` calls the callback an extension registered for ID; the
    # bpy module has no `-c`, so record the callbacks and call them (step_cli)
    cli_commands: dict = {}
    _register_cli = bpy.utils.register_cli_command

    def recording_register_cli(cmd_id, execute):
        cli_commands[cmd_id] = execute
        return _register_cli(cmd_id, execute)

    bpy.utils.register_cli_command = recording_register_cli
    ext_dir = Path(bpy.utils.user_resource("EXTENSIONS"))
    site_packages = (
        ext_dir
        / ".local"
        / "lib"
        / (f"python{sys.version_info[0]}.{sys.version_info[1]}")
        / "site-packages"
    )
    summary["extensions_dir"] = str(ext_dir)

    def install() -> dict:
        if not _under(str(ext_dir), user_res):
            raise AssertionError(f"extensions dir {ext_dir} is not under {user_res}")
        t0 = time.monotonic()
        res = bpy.ops.extensions.package_install_files(
            filepath=str(args.zip.resolve()), repo=REPO, enable_on_install=True
        )
        if res != {"FINISHED"}:
            raise AssertionError(f"package_install_files returned {res}")
        pkg_dir = ext_dir / REPO / EXT_ID
        if not (pkg_dir / "blender_manifest.toml").is_file():
            raise AssertionError(f"{pkg_dir} has no manifest after install")
        installed = sorted(p.name for p in pkg_dir.iterdir())
        n_site = len(list(site_packages.iterdir())) if site_packages.is_dir() else 0
        size = sum(f.stat().st_size for f in site_packages.rglob("*") if f.is_file())
        return {
            "install_seconds": round(time.monotonic() - t0, 2),
            "package_entries": installed,
            "site_packages_entries": n_site,
            "site_packages_mb": round(size / 1e6, 1),
        }

    if check.step("install", install) is None:
        return finish(check, summary)

    def enabled() -> dict:
        import addon_utils

        if ADDON_MODULE not in bpy.context.preferences.addons:
            raise AssertionError(f"{ADDON_MODULE} not enabled after install")
        is_enabled, is_loaded = addon_utils.check(ADDON_MODULE)
        if not (is_enabled and is_loaded):
            raise AssertionError(f"addon_utils.check: {is_enabled=}, {is_loaded=}")
        mod = sys.modules[ADDON_MODULE]
        if not _under(mod.__file__, ext_dir):
            raise AssertionError(f"{ADDON_MODULE} loaded from {mod.__file__}")
        ids = importlib.import_module(f"{ADDON_MODULE}.addon.ids")
        state["ids"] = ids
        wanted = sorted(getattr(ids, n) for n in dir(ids) if n.startswith("OP_"))
        have = sorted(f"focalgrid.{n}" for n in dir(bpy.ops.focalgrid))
        missing = [op for op in wanted if op not in have]
        if missing:
            raise AssertionError(f"operators not registered: {missing}; have {have}")
        return {"module_file": mod.__file__, "operators": have}

    check.step("enabled", enabled)

    width, height = (int(v) for v in args.frame.lower().split("x"))
    if check.steps["enabled"]["ok"]:
        inst = sys.modules[ADDON_MODULE]
        summary["calibrator_missing"] = _installed_status(inst, "calibrator")
        summary["fabrication_missing"] = _installed_status(inst, "fabrication")
        ids = state["ids"]
        gen = check.step("generate", lambda: step_generate(bpy, ids, width, height))
        if gen is not None:
            inventory = gen.pop("inventory")
            check.step(
                "generate_again", lambda: step_generate_again(bpy, ids, inventory)
            )
            if summary["calibrator_missing"]:
                print(
                    f"[check] render_verify: skipped ({summary['calibrator_missing']})",
                    file=sys.stderr,
                )
            else:
                rv = check.step(
                    "render_verify",
                    lambda: step_render_verify(bpy, out_dir, args.samples, width),
                )
                if rv is not None:
                    check.step(
                        "calibrate_image",
                        lambda: step_calibrate_image(bpy, out_dir, width),
                    )
        if summary["fabrication_missing"]:
            print(
                f"[check] export: skipped ({summary['fabrication_missing']})",
                file=sys.stderr,
            )
        else:
            check.step("export", lambda: step_export(bpy, out_dir))
        check.step(
            "cli_command",
            lambda: step_cli_command(cli_commands, out_dir, args.frame, args.samples),
        )

    def bundled_imports() -> dict:
        origins = {}
        for name in BUNDLED_MODULES:
            mod = importlib.import_module(name)
            origins[name] = mod.__file__
            if not _under(mod.__file__, site_packages):
                raise AssertionError(f"{name} imported from {mod.__file__}")
        stray = sorted(
            m for m in sys.modules if m == EXT_ID or m.startswith(EXT_ID + ".")
        )
        if stray:
            raise AssertionError(f"absolute `focalgrid` modules imported: {stray[:5]}")
        return {"origins": origins}

    check.step("bundled_imports", bundled_imports)

    def disable() -> dict:
        res = bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
        if res != {"FINISHED"}:
            raise AssertionError(f"addon_disable returned {res}")
        if ADDON_MODULE in bpy.context.preferences.addons:
            raise AssertionError("still listed in preferences.addons")
        if left := list(dir(bpy.ops.focalgrid)):
            raise AssertionError(f"operators still registered: {left}")
        return {}

    check.step("disable", disable)

    def uninstall() -> dict:
        repos = bpy.context.preferences.extensions.repos
        index = next(i for i, r in enumerate(repos) if r.module == REPO)
        res = bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id=EXT_ID)
        if res != {"FINISHED"}:
            raise AssertionError(f"package_uninstall returned {res}")
        pkg_dir = ext_dir / REPO / EXT_ID
        if pkg_dir.exists():
            raise AssertionError(f"{pkg_dir} still exists")
        left = (
            sorted(p.name for p in site_packages.iterdir())
            if (site_packages.is_dir())
            else []
        )
        if left:
            raise AssertionError(f"wheels left in site-packages: {left[:8]}")
        return {}

    check.step("uninstall", uninstall)
    return finish(check, summary)


def _installed_status(pkg, what: str) -> str:
    """What the installed add-on says is missing ("" if nothing): its own checks."""
    if what == "calibrator":
        # render_verify needs calibrate() and the overlay writer
        for mod in (".calib.pipeline", ".calib.overlay"):
            try:
                importlib.import_module(mod, pkg.__name__)
            except ImportError as exc:
                return f"{pkg.__name__}{mod} does not import: {exc}"
        return ""
    operators = importlib.import_module(".addon.operators", pkg.__name__)
    return operators.fabrication_status()


def finish(check: Checker, summary: dict) -> int:
    """Print the JSON summary as the last line; return the exit status."""
    summary["ok"] = check.ok and not summary.get("network_attempts")
    summary["steps"] = check.steps
    sys.stdout.flush()
    print(json.dumps(summary), flush=True)
    return 0 if check.ok else 1


if __name__ == "__main__":
    sys.exit(main())
