#!/usr/bin/env python3
"""Build and validate the focalgrid Blender extension zips, one per platform and Python.

Blender 4.5 LTS and 5.0 run Python 3.11, Blender 5.1 and later Python 3.13, and
compiled wheels are per Python, so each platform gets two zips: one for each
:data:`PYTHONS` entry, whose manifest declares the Blender range it is for
(``blender_version_min`` / ``blender_version_max``) and whose file name says so
(``focalgrid-0.1.0-blender4.5-5.0-cp311-linux_x64.zip``). For each (platform,
Python) this script

1. reads the committed list ``requirements/cpXY.txt`` (exact pins of the closure of
   opencv-python-headless, build123d, scipy and matplotlib, less what Blender ships
   itself: numpy, requests, ...; see :data:`BLENDER_SHIPPED`), checks that it meets
   pyproject.toml's pins, and finds each pinned wheel for that platform and Python
   (``pip install --dry-run --no-deps --report`` with ``--platform``/
   ``--python-version``); every requirement those wheels declare must be in the list
   or shipped by Blender (:func:`closure_problems`; numpy>=2 declared by the few
   wheels in :data:`NUMPY_DECLARED_NOT_NEEDED` is allowed beside Blender 4.5's 1.26);
2. downloads the missing ones with ``pip download --no-deps`` into a per-platform
   cache (``wheels/<platform>/``, gitignored) and checks their sha256;
3. copies the extension sources into a build directory, links the wheels in as
   ``./wheels/*.whl`` and writes a generated ``blender_manifest.toml`` there with
   ``platforms = [<platform>]``, the Python's Blender range and ``wheels = [...]``
   (the committed manifest stays untouched);
4. runs Blender's own extension CLI (``blender_ext.py``, shipped inside the bpy
   wheel) ``build --split-platforms`` and ``validate`` on the zip;
5. prints the zip's size and fails if it is over :data:`MAX_ZIP_MB`.

The extension never bundles numpy: every Blender ships its own, and an extension
cannot replace it.

Usage::

    python scripts/build_extension.py --platform linux-x64 --python 3.11
    python scripts/build_extension.py --platform all --out dist/

Exit status 0 on success, 1 on any failure (the failing step is printed).
"""

from __future__ import annotations

import argparse
import enum
import hashlib
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
MANIFEST_NAME = "blender_manifest.toml"
REQUIREMENTS_DIR = REPO_ROOT / "requirements"
MAX_ZIP_MB = 350.0


@dataclass(frozen=True)
class PythonTarget:
    """One Python that Blender runs, and the Blender versions that run it.

    Attributes:
        version: ``"3.11"``.
        blender_min: First Blender version with this Python (``blender_version_min``;
            for 3.11 the extension's own minimum, 4.5 LTS).
        blender_max: First Blender version *without* it (``blender_version_max`` is
            exclusive). For 3.13 it is the version after the newest tested one
            (pyproject.toml's bpy range ends there too): a later Blender may move to
            another Python, and a zip of cp313 wheels would not load there.
        numpy: The numpy those Blender versions ship (bpy's own pin), which the
            bundled wheels must work with.
    """

    version: str
    blender_min: str
    blender_max: str
    numpy: str

    @property
    def tag(self) -> str:
        """``cp311``: the wheel tag, and the name of its requirements list."""
        return "cp" + self.version.replace(".", "")

    @property
    def requirements(self) -> Path:
        """The committed list of what the zips for this Python bundle."""
        return REQUIREMENTS_DIR / f"{self.tag}.txt"

    @property
    def label(self) -> str:
        """``blender4.5-5.0``: the Blender series this Python's zip is for."""
        first = ".".join(self.blender_min.split(".")[:2])
        major, minor = (int(v) for v in self.blender_max.split(".")[:2])
        last = f"{major}.{minor - 1}" if minor > 0 else f"{major - 1}.x"
        return f"blender{first}-{last}"


#: The Pythons Blender runs, oldest first. Blender 4.2-4.5 and 5.0 use Python 3.11
#: (and numpy 1.26: bpy 4.5 and 5.0 require numpy>=1.26,<2); 5.1 and later 3.13
#: (numpy 2.x).
PYTHONS: dict[str, PythonTarget] = {
    "3.11": PythonTarget(
        "3.11", blender_min="4.5.0", blender_max="5.1.0", numpy="1.26.4"
    ),
    "3.13": PythonTarget("3.13", blender_min="5.1.0", blender_max="5.4.0", numpy="2.2"),
}

#: Wheels that declare numpy>=2 but import and pass the tests on numpy 1.26 (built
#: against numpy 2's ABI, which runs on 1.26): bundled for Blender 4.5/5.0 anyway.
#: Any other wheel whose numpy requirement Blender's numpy does not meet fails the
#: build.
NUMPY_DECLARED_NOT_NEEDED = frozenset(
    {"opencv-python-headless", "build123d", "ocp-gordon", "threejs-materials"}
)

#: Distributions the extension imports at run time (pins taken from pyproject.toml):
#: OpenCV and scipy for calib/, build123d for cad/, matplotlib for cad/'s PDF export.
EXTENSION_REQUIREMENTS = ("opencv-python-headless", "build123d", "scipy", "matplotlib")

#: Distributions Blender ships in its own Python, never bundled: the bpy wheel's
#: requirements and their dependencies (numpy, requests, zstandard, cython, cattrs).
BLENDER_SHIPPED = frozenset(
    {
        "numpy",
        "requests",
        "certifi",
        "idna",
        "urllib3",
        "charset-normalizer",
        "zstandard",
        "cython",
        "cattrs",
        "attrs",
    }
)


class Platform(enum.StrEnum):
    """Blender extension platforms this script builds for."""

    LINUX_X64 = "linux-x64"
    WINDOWS_X64 = "windows-x64"
    MACOS_ARM64 = "macos-arm64"


@dataclass(frozen=True)
class PlatformSpec:
    """How to resolve wheels for one Blender platform.

    Attributes:
        pip_platforms: Wheel platform tags pip may accept (``--platform``), newest
            first. Linux: Blender 5.x needs glibc 2.28. macOS: opencv-python-headless
            5.1 only has macosx_15_0_arm64 wheels (5.0 has 13_0, older 4.x 11_0), so
            the macOS zip needs macOS 15 or newer.
        markers: The platform's environment-marker values. pip evaluates markers
            (``sys_platform == "win32"``) against the machine running pip, not the
            target, so the script evaluates the requirement lists' markers (IPython's
            colorama on Windows, pexpect elsewhere) itself, for the target: the zips
            are the same whichever OS builds them.
    """

    pip_platforms: tuple[str, ...]
    markers: dict[str, str]


_MANYLINUX = tuple(f"manylinux_2_{m}_x86_64" for m in range(28, 4, -1))
PLATFORMS: dict[Platform, PlatformSpec] = {
    Platform.LINUX_X64: PlatformSpec(
        pip_platforms=(
            *_MANYLINUX,
            "manylinux2014_x86_64",
            "manylinux2010_x86_64",
            "manylinux1_x86_64",
        ),
        markers={
            "sys_platform": "linux",
            "platform_system": "Linux",
            "os_name": "posix",
            "platform_machine": "x86_64",
        },
    ),
    Platform.WINDOWS_X64: PlatformSpec(
        pip_platforms=("win_amd64",),
        markers={
            "sys_platform": "win32",
            "platform_system": "Windows",
            "os_name": "nt",
            "platform_machine": "AMD64",
        },
    ),
    Platform.MACOS_ARM64: PlatformSpec(
        pip_platforms=tuple(f"macosx_{v}_0_arm64" for v in range(15, 10, -1)),
        markers={
            "sys_platform": "darwin",
            "platform_system": "Darwin",
            "os_name": "posix",
            "platform_machine": "arm64",
        },
    ),
}


def marker_environment(platform: Platform, python: PythonTarget) -> dict[str, str]:
    """The environment markers of CPython ``python`` on ``platform`` (Blender's)."""
    return {
        **PLATFORMS[platform].markers,
        "python_version": python.version,
        "python_full_version": f"{python.version}.0",
        "implementation_name": "cpython",
        "platform_python_implementation": "CPython",
        "extra": "",
    }


def _packaging():
    """``packaging`` (a dependency of the dev venv), or pip's vendored copy."""
    try:
        from packaging import markers, requirements, specifiers, version
    except ImportError:  # pragma: no cover - pip always has it
        from pip._vendor.packaging import markers, requirements, specifiers, version
    return markers, requirements, specifiers, version


class BuildError(Exception):
    """A build step failed; the message says which and why."""


@dataclass(frozen=True)
class Pin:
    """One line of a requirements list: ``name==version`` and an optional marker."""

    name: str
    version: str
    marker: str | None = None

    def applies(self, env: dict[str, str]) -> bool:
        """Whether the pin is for the environment ``env`` (its marker holds)."""
        if self.marker is None:
            return True
        markers = _packaging()[0]
        return markers.Marker(self.marker).evaluate(env)


def read_pins(path: Path) -> list[Pin]:
    """Read a requirements list of exact pins (``name==version [; marker]``).

    Args:
        path: The list (comments and blank lines are skipped).

    Returns:
        The pins, in file order.

    Raises:
        BuildError: If a line is not an exact pin, or a name is listed twice.
    """
    pins: list[Pin] = []
    seen: set[str] = set()
    for n, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        req, _, marker = (s.strip() for s in line.partition(";"))
        m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([A-Za-z0-9.+!_-]+)", req)
        if m is None:
            raise BuildError(
                f"{path.name}:{n}: not an exact pin name==version: {raw!r}"
            )
        name = canonical_name(m.group(1))
        if name in seen:
            raise BuildError(f"{path.name}:{n}: {name} is listed twice")
        seen.add(name)
        pins.append(Pin(name, m.group(2), marker or None))
    return pins


@dataclass(frozen=True)
class Wheel:
    """One resolved wheel: distribution name, version, file name, url, sha256."""

    name: str
    version: str
    filename: str
    url: str
    sha256: str | None


def log(msg: str) -> None:
    """Print one progress line (flushed, so CI logs show it at once)."""
    print(f"[build_extension] {msg}", flush=True)


def canonical_name(name: str) -> str:
    """Return the PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirements_from_pyproject(pyproject: Path) -> list[str]:
    """Return the pinned requirements of :data:`EXTENSION_REQUIREMENTS`.

    Args:
        pyproject: Path to pyproject.toml.

    Returns:
        Requirement strings as written in ``[project] dependencies``.

    Raises:
        BuildError: If one of the names is not in the dependencies.
    """
    deps = tomllib.loads(pyproject.read_text())["project"]["dependencies"]
    by_name = {
        canonical_name(re.split(r"[<>=!~;\[ ]", d, maxsplit=1)[0]): d for d in deps
    }
    missing = [n for n in EXTENSION_REQUIREMENTS if canonical_name(n) not in by_name]
    if missing:
        raise BuildError(f"pyproject.toml does not list {missing}")
    return [by_name[canonical_name(n)] for n in EXTENSION_REQUIREMENTS]


def _pip_platform_args(spec: PlatformSpec, python: PythonTarget) -> list[str]:
    args = ["--only-binary=:all:", "--python-version", python.version]
    for tag in spec.pip_platforms:
        args += ["--platform", tag]
    return args


def pin_problems(pins: list[Pin], requirements: list[str]) -> list[str]:
    """Where a list's pins do not meet pyproject.toml's requirements.

    Args:
        pins: The list's pins.
        requirements: Requirement strings (:func:`requirements_from_pyproject`).

    Returns:
        One message per requirement that is missing or not met (empty when fine).
    """
    _, requirements_mod, _, _ = _packaging()
    by_name = {p.name: p for p in pins}
    problems = []
    for text in requirements:
        req = requirements_mod.Requirement(text)
        pin = by_name.get(canonical_name(req.name))
        if pin is None:
            problems.append(f"{req.name} is not in the list")
        elif not req.specifier.contains(pin.version, prereleases=True):
            problems.append(f"{pin.name}=={pin.version} does not meet {text!r}")
    return problems


def closure_problems(
    metadata: dict[str, dict], env: dict[str, str], python: PythonTarget
) -> tuple[list[str], list[str]]:
    """Check that a set of wheels needs nothing beyond itself and Blender's Python.

    Args:
        metadata: Canonical name -> the wheel's core metadata as pip's report gives
            it (``version``, ``requires_dist``).
        env: Environment markers of the target (:func:`marker_environment`).
        python: The target Python (its Blender's numpy).

    Returns:
        ``(problems, numpy_notes)``: a requirement that is neither in the set nor
        shipped by Blender, or whose pinned version does not meet it, is a problem; a
        numpy requirement that Blender's numpy does not meet is a note for the
        wheels in :data:`NUMPY_DECLARED_NOT_NEEDED` and a problem for any other.
    """
    _, requirements_mod, _, _ = _packaging()
    problems, notes = [], []
    for name, md in sorted(metadata.items()):
        for text in md.get("requires_dist") or []:
            req = requirements_mod.Requirement(text)
            if req.marker is not None and not req.marker.evaluate(env):
                continue
            dep = canonical_name(req.name)
            if dep == "numpy":
                if not req.specifier.contains(python.numpy, prereleases=True):
                    msg = (
                        f"{name} declares {text!r}; Blender ships numpy {python.numpy}"
                    )
                    (notes if name in NUMPY_DECLARED_NOT_NEEDED else problems).append(
                        msg
                    )
            elif dep in metadata:
                have = metadata[dep]["version"]
                if not req.specifier.contains(have, prereleases=True):
                    problems.append(f"{name} requires {text!r}, the list has {have}")
            elif dep not in BLENDER_SHIPPED:
                problems.append(
                    f"{name} requires {text!r}: not in the list, not in Blender"
                )
    return problems, notes


def resolve_wheels(
    platform: Platform, python: PythonTarget, *, work_dir: Path
) -> list[Wheel]:
    """Find the wheels to bundle for ``platform`` and ``python``.

    Args:
        platform: Target platform.
        python: Target Python; its list ``requirements/cpXY.txt`` is what is bundled.
        work_dir: Scratch directory for pip's JSON report.

    Returns:
        The list's wheels for that platform (markers evaluated for it), sorted by
        name.

    Raises:
        BuildError: If the list does not meet pyproject.toml's pins, pip cannot find
            a pinned wheel, something is not a wheel, or the set needs a distribution
            that is neither in it nor shipped by Blender (:func:`closure_problems`).
    """
    spec = PLATFORMS[platform]
    env = marker_environment(platform, python)
    pins = read_pins(python.requirements)
    if problems := pin_problems(
        pins, requirements_from_pyproject(REPO_ROOT / "pyproject.toml")
    ):
        raise BuildError(
            f"{python.requirements.name} does not meet pyproject.toml: "
            + "; ".join(problems)
        )
    if shipped := sorted(p.name for p in pins if p.name in BLENDER_SHIPPED):
        raise BuildError(
            f"{python.requirements.name} lists what Blender ships: {shipped}"
        )
    wanted = [p for p in pins if p.applies(env)]
    report = work_dir / f"pip-report-{platform}-{python.tag}.json"
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "install",
        "--dry-run",
        "--no-deps",
        "--ignore-installed",
        "--quiet",
        "--disable-pip-version-check",
        "--report",
        str(report),
        *_pip_platform_args(spec, python),
        *(f"{p.name}=={p.version}" for p in wanted),
    ]
    run_checked(
        cmd, what=f"find the wheels of {python.requirements.name} for {platform}"
    )
    data = json.loads(report.read_text())
    wheels = []
    metadata: dict[str, dict] = {}
    for item in data["install"]:
        name = canonical_name(item["metadata"]["name"])
        metadata[name] = item["metadata"]
        url = item["download_info"]["url"]
        filename = url.rsplit("/", 1)[-1].split("#", 1)[0]
        if not filename.endswith(".whl"):
            raise BuildError(f"{name}: resolved to a non-wheel file {filename}")
        hashes = item["download_info"].get("archive_info", {}).get("hashes", {})
        wheels.append(
            Wheel(
                name=name,
                version=item["metadata"]["version"],
                filename=filename,
                url=url,
                sha256=hashes.get("sha256"),
            )
        )
    if missing := sorted({p.name for p in wanted} - set(metadata)):
        raise BuildError(f"pip found no wheel for {missing} ({platform}, {python.tag})")
    problems, notes = closure_problems(metadata, env, python)
    if problems:
        raise BuildError(
            f"{python.requirements.name} is incomplete for {platform}:\n"
            + "\n".join(problems)
        )
    for note in notes:
        log(f"  numpy: {note} (tested to work)")
    return sorted(wheels, key=lambda w: w.name)


#: Wheel platform tags accepted per target (prefix match on each dotted tag).
_PLATFORM_TAG_PREFIXES: dict[Platform, tuple[str, ...]] = {
    Platform.LINUX_X64: ("manylinux",),
    Platform.WINDOWS_X64: ("win_amd64",),
    Platform.MACOS_ARM64: ("macosx_",),
}
_PLATFORM_TAG_SUFFIXES: dict[Platform, tuple[str, ...]] = {
    Platform.LINUX_X64: ("_x86_64",),
    Platform.WINDOWS_X64: ("win_amd64",),
    Platform.MACOS_ARM64: ("_arm64", "_universal2"),
}


def wheel_tag_problems(
    platform: Platform, filenames: list[str], python: str = "3.13"
) -> list[str]:
    """Wheels that a Blender running CPython ``python`` on ``platform`` could not load.

    Args:
        platform: Target platform.
        filenames: Wheel file names.
        python: The Python version (``"3.11"``, ``"3.13"``).

    Returns:
        One message per unusable wheel (empty when all are fine).
    """
    cp = "cp" + python.replace(".", "")
    minor = int(python.split(".")[1])
    problems = []
    for name in filenames:
        parts = name[: -len(".whl")].split("-")
        if len(parts) < 5:
            problems.append(f"{name}: not a wheel file name")
            continue
        pys, abis, plats = (t.split(".") for t in parts[-3:])
        py_ok = any(
            t in {"py3", cp}
            or (
                re.fullmatch(r"cp3\d+", t) is not None
                and "abi3" in abis
                and int(t[3:]) <= minor
            )
            for t in pys
        )
        abi_ok = any(t in {"none", "abi3", cp} for t in abis)
        plat_ok = plats == ["any"] or any(
            t.startswith(_PLATFORM_TAG_PREFIXES[platform])
            and t.endswith(_PLATFORM_TAG_SUFFIXES[platform])
            for t in plats
        )
        if not (py_ok and abi_ok and plat_ok):
            problems.append(f"{name}: not for CPython {python} on {platform}")
    return problems


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def download_wheels(
    platform: Platform, python: PythonTarget, wheels: list[Wheel], *, cache: Path
) -> None:
    """Download the wheels missing from ``cache`` and check every sha256.

    Args:
        platform: Target platform (for pip's ``--platform`` tags).
        python: Target Python (for ``--python-version``).
        wheels: The resolved wheels.
        cache: Per-platform wheel cache directory.

    Raises:
        BuildError: If a download fails or a file's hash does not match.
    """
    cache.mkdir(parents=True, exist_ok=True)
    missing = [w for w in wheels if not (cache / w.filename).is_file()]
    log(
        f"{platform}: {len(wheels)} wheels, {len(wheels) - len(missing)} cached, "
        f"{len(missing)} to download into {cache}"
    )
    if missing:
        cmd = [
            sys.executable,
            "-m",
            "pip",
            "download",
            "--no-deps",
            "--disable-pip-version-check",
            "--progress-bar",
            "off",
            "--dest",
            str(cache),
            *_pip_platform_args(PLATFORMS[platform], python),
            *(f"{w.name}=={w.version}" for w in missing),
        ]
        run_checked(cmd, what=f"download wheels for {platform}")
    for w in wheels:
        path = cache / w.filename
        if not path.is_file():
            raise BuildError(f"pip did not download {w.filename}")
        if w.sha256 is not None and _sha256(path) != w.sha256:
            path.unlink()
            raise BuildError(f"{w.filename}: sha256 mismatch (deleted; run again)")


def find_blender_ext() -> Path:
    """Locate Blender's extension CLI inside the installed bpy wheel.

    Returns:
        Path to ``bpy/<version>/scripts/addons_core/bl_pkg/cli/blender_ext.py``.

    Raises:
        BuildError: If bpy is not installed or the script is not found.
    """
    spec = importlib.util.find_spec("bpy")  # does not import bpy
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("bpy is not installed in this Python (pip install bpy)")
    for location in spec.submodule_search_locations:
        found = sorted(
            Path(location).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py")
        )
        if found:
            return found[-1]
    raise BuildError("blender_ext.py not found inside the bpy package")


def generated_manifest(
    text: str,
    platform: Platform,
    wheel_paths: list[str],
    python: PythonTarget | None = None,
) -> str:
    """Return the manifest text for one platform's (and Python's) build.

    Args:
        text: The committed blender_manifest.toml.
        platform: The single platform this build is for.
        wheel_paths: ``./wheels/<file>.whl`` paths, relative to the build root.
        python: The Python the wheels are for; its Blender range replaces the
            committed ``blender_version_min`` and adds ``blender_version_max``. None
            keeps the committed range.

    Returns:
        The manifest with ``platforms = ["<platform>"]``, a ``wheels`` list and the
        Blender range.

    Raises:
        BuildError: If the manifest has no one-line ``platforms = [...]`` or
            ``blender_version_min = ...`` entry, already lists wheels or a maximum,
            or the Python's range starts below the committed minimum.
    """
    if re.search(r"(?m)^wheels\s*=", text):
        raise BuildError(f"{MANIFEST_NAME} must not list wheels (the build adds them)")
    if re.search(r"(?m)^blender_version_max\s*=", text):
        raise BuildError(f"{MANIFEST_NAME} must not set blender_version_max (per zip)")
    pattern = re.compile(r"(?m)^platforms\s*=\s*\[[^\]\n]*\]\s*$")
    if len(pattern.findall(text)) != 1:
        raise BuildError(f"{MANIFEST_NAME}: expected one line `platforms = [...]`")
    wheels = "".join(f'  "{p}",\n' for p in wheel_paths)
    block = f'platforms = ["{platform}"]\n\nwheels = [\n{wheels}]'
    text = pattern.sub(lambda _m: block, text)
    if python is None:
        return text
    vmin = re.compile(r'(?m)^blender_version_min\s*=\s*"([0-9.]+)"\s*$')
    found = vmin.findall(text)
    if len(found) != 1:
        raise BuildError(
            f"{MANIFEST_NAME}: expected one line `blender_version_min = ...`"
        )
    if _version_tuple(python.blender_min) < _version_tuple(found[0]):
        raise BuildError(
            f"Python {python.version}'s Blender {python.blender_min} is below the "
            f"extension's blender_version_min {found[0]}"
        )
    lines = (
        f'blender_version_min = "{python.blender_min}"\n'
        f'blender_version_max = "{python.blender_max}"'
    )
    return vmin.sub(lambda _m: lines, text)


def _version_tuple(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split("."))


def zip_name(manifest: dict, platform: Platform, python: PythonTarget) -> str:
    """``focalgrid-0.1.0-blender4.5-5.0-cp311-linux_x64.zip``: the id, version,
    Blender range, Python and platform of one zip."""
    plat = str(platform).replace("-", "_")
    return (
        f"{manifest['id']}-{manifest['version']}-{python.label}-{python.tag}-{plat}.zip"
    )


#: Top-level entries never copied into the build directory (the manifest's
#: paths_exclude_pattern does the exact filtering; this only avoids copying bulk).
_COPY_SKIP = {
    ".git",
    ".venv",
    "venv",
    "wheels",
    "build",
    "dist",
    "renders",
    "benchmarks",
    "out",
    "tests",
    "docs",
    "scripts",
    "requirements",
}


def stage_sources(src: Path, dst: Path) -> None:
    """Copy the extension sources from ``src`` to a fresh ``dst``.

    Args:
        src: Repository root.
        dst: Build directory (deleted first if it exists).
    """
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for entry in sorted(src.iterdir()):
        # dot-entries (.git, .venv, .venv-bpy-4.5.18, caches) are never in the zip
        if entry.name.startswith(".") or entry.name in _COPY_SKIP:
            continue
        if entry.name.endswith((".zip", ".egg-info")):
            continue
        if entry.is_dir():
            shutil.copytree(entry, dst / entry.name, ignore=ignore)
        elif entry.is_file():
            shutil.copy2(entry, dst / entry.name)


def _link_or_copy(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def run_checked(cmd: list[str], *, what: str, cwd: Path | None = None) -> str:
    """Run ``cmd``; return its stdout, raise :class:`BuildError` on failure.

    Args:
        cmd: Command and arguments.
        what: Short description for messages.
        cwd: Working directory.

    Returns:
        The command's standard output.

    Raises:
        BuildError: If the command exits non-zero.
    """
    log(f"{what} ...")
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    dt = time.monotonic() - t0
    if proc.returncode != 0:
        raise BuildError(
            f"{what} failed (exit {proc.returncode}) after {dt:.1f} s:\n"
            f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}"
        )
    log(f"{what}: ok ({dt:.1f} s)")
    return proc.stdout


def build_platform(
    platform: Platform,
    python: PythonTarget,
    *,
    out_dir: Path,
    wheels_dir: Path,
    build_dir: Path,
    blender_ext: Path,
) -> Path:
    """Resolve, download, build and validate the zip of one platform and Python.

    Args:
        platform: Target platform.
        python: Target Python (and so Blender range).
        out_dir: Where the zip goes.
        wheels_dir: Wheel cache root (``<wheels_dir>/<platform>/``).
        build_dir: Scratch build directory root.
        blender_ext: Path to Blender's ``blender_ext.py``.

    Returns:
        Path of the validated zip.

    Raises:
        BuildError: If any step fails or the zip exceeds :data:`MAX_ZIP_MB`.
    """
    t0 = time.monotonic()
    key = f"{platform} {python.tag} ({python.label})"
    log(f"=== {key} ===")
    build_dir.mkdir(parents=True, exist_ok=True)
    wheels = resolve_wheels(platform, python, work_dir=build_dir)
    if bundled := sorted({w.name for w in wheels} & BLENDER_SHIPPED):
        raise BuildError(f"would bundle what Blender ships: {bundled}")
    if problems := wheel_tag_problems(
        platform, [w.filename for w in wheels], python.version
    ):
        raise BuildError("unusable wheels resolved:\n" + "\n".join(problems))
    for w in wheels:
        log(f"  {w.name} {w.version}: {w.filename}")
    cache = wheels_dir / str(platform)
    download_wheels(platform, python, wheels, cache=cache)

    stage = build_dir / f"src-{platform}-{python.tag}"
    stage_sources(REPO_ROOT, stage)
    (stage / "wheels").mkdir()
    for w in wheels:
        _link_or_copy(cache / w.filename, stage / "wheels" / w.filename)
    manifest = (REPO_ROOT / MANIFEST_NAME).read_text()
    paths = [f"./wheels/{w.filename}" for w in wheels]
    manifest_text = generated_manifest(manifest, platform, paths, python)
    (stage / MANIFEST_NAME).write_text(manifest_text)
    wheel_mb = sum((cache / w.filename).stat().st_size for w in wheels) / 1e6
    log(f"{key}: staged sources and {len(wheels)} wheels ({wheel_mb:.1f} MB)")

    out_dir.mkdir(parents=True, exist_ok=True)
    stamp = build_dir / f"out-{platform}-{python.tag}"
    if stamp.exists():
        shutil.rmtree(stamp)
    stamp.mkdir()
    ext = [sys.executable, str(blender_ext)]
    run_checked(
        [
            *ext,
            "build",
            "--source-dir",
            str(stage),
            "--output-dir",
            str(stamp),
            "--split-platforms",
        ],
        what=f"blender_ext build --split-platforms ({key})",
    )
    zips = sorted(stamp.glob("*.zip"))
    if len(zips) != 1:
        raise BuildError(f"expected one zip from the build, got {zips}")
    zip_path = out_dir / zip_name(tomllib.loads(manifest_text), platform, python)
    if zip_path.exists():
        zip_path.unlink()
    shutil.move(zips[0], zip_path)
    run_checked(
        [*ext, "validate", str(zip_path)], what=f"blender_ext validate {zip_path.name}"
    )
    with zipfile.ZipFile(zip_path) as zf:
        names = zf.namelist()
    tops = {n: n.split("/", 1)[0] for n in names}
    bad = [
        n
        for n, top in tops.items()
        if top in _COPY_SKIP - {"wheels"} or top.startswith(".")
    ]
    if bad:
        raise BuildError(f"{zip_path.name} contains excluded paths: {bad[:5]}")
    size_mb = zip_path.stat().st_size / 1e6
    log(
        f"{key}: {zip_path} = {size_mb:.1f} MB ({len(names)} entries), "
        f"{time.monotonic() - t0:.1f} s"
    )
    if size_mb > MAX_ZIP_MB:
        raise BuildError(f"{zip_path.name} is {size_mb:.1f} MB > {MAX_ZIP_MB} MB")
    return zip_path


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog="build_extension.py",
        description=(
            "Build and validate the focalgrid Blender extension zip(s) with "
            "Blender's own extension CLI, bundling the needed wheels per platform."
        ),
    )
    parser.add_argument(
        "--platform",
        required=True,
        choices=[*(str(p) for p in Platform), "all"],
        help="platform to build for, or 'all'",
    )
    parser.add_argument(
        "--python",
        default="all",
        choices=[*PYTHONS, "all"],
        help="Python the zip is for: 3.11 (Blender 4.5 LTS, 5.0), 3.13 (Blender "
        "5.1-5.3), or 'all' (default: one zip per Python)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=REPO_ROOT / "dist",
        help="output directory for the zips (default: dist/)",
    )
    parser.add_argument(
        "--wheels-dir",
        type=Path,
        default=REPO_ROOT / "wheels",
        help="wheel cache, one sub-folder per platform (default: wheels/)",
    )
    parser.add_argument(
        "--build-dir",
        type=Path,
        default=REPO_ROOT / "build" / "extension",
        help="scratch directory (default: build/extension/)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print a JSON summary {platform: {python: {zip, size_mb, "
        "blender_version_min, blender_version_max}}} as the last line",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parse_args(argv)
    platforms = list(Platform) if args.platform == "all" else [Platform(args.platform)]
    pythons = list(PYTHONS.values()) if args.python == "all" else [PYTHONS[args.python]]
    summary: dict[str, dict[str, dict[str, object]]] = {}
    try:
        blender_ext = find_blender_ext()
        log(f"using {blender_ext}")
        for platform in platforms:
            for python in pythons:
                zip_path = build_platform(
                    platform,
                    python,
                    out_dir=args.out.resolve(),
                    wheels_dir=args.wheels_dir.resolve(),
                    build_dir=args.build_dir.resolve(),
                    blender_ext=blender_ext,
                )
                summary.setdefault(str(platform), {})[python.version] = {
                    "zip": str(zip_path),
                    "size_mb": round(zip_path.stat().st_size / 1e6, 1),
                    "blender_version_min": python.blender_min,
                    "blender_version_max": python.blender_max,
                }
    except BuildError as exc:
        print(f"[build_extension] ERROR: {exc}", file=sys.stderr, flush=True)
        return 1
    for platform, per_python in summary.items():
        for version, info in per_python.items():
            log(f"{platform} Python {version}: {info['size_mb']} MB  {info['zip']}")
    if args.json:
        print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
