#!/usr/bin/env python3
"""Build and validate the focalgrid Blender extension zips, one per platform.

For each platform this script

1. resolves the wheels the extension needs on that platform (``pip install --dry-run
   --report`` with ``--platform``/``--python-version 3.13``: opencv-python-headless,
   build123d and its whole closure, scipy, matplotlib), leaving out what Blender ships
   itself (numpy, requests, ...; see :data:`BLENDER_SHIPPED`);
2. downloads the missing ones with ``pip download --no-deps`` into a per-platform
   cache (``wheels/<platform>/``, gitignored) and checks their sha256;
3. copies the extension sources into a build directory, links the wheels in as
   ``./wheels/*.whl`` and writes a generated ``blender_manifest.toml`` there with
   ``platforms = [<platform>]`` and ``wheels = [...]`` (the committed manifest stays
   untouched);
4. runs Blender's own extension CLI (``blender_ext.py``, shipped inside the bpy
   wheel) ``build --split-platforms`` and ``validate`` on the zip;
5. prints the zip's size and fails if it is over :data:`MAX_ZIP_MB`.

Usage::

    python scripts/build_extension.py --platform linux-x64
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
PYTHON_VERSION = "3.13"
MAX_ZIP_MB = 350.0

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
        extra: Requirements added for this platform. pip evaluates environment
            markers (``sys_platform == "win32"``) against the machine running pip, not
            the target, so IPython's platform-conditional dependencies are spelled
            out here to make the result independent of the build host.
        drop: Distributions removed from the resolved set for this platform.
    """

    pip_platforms: tuple[str, ...]
    extra: tuple[str, ...] = ()
    drop: frozenset[str] = frozenset()


_MANYLINUX = tuple(f"manylinux_2_{m}_x86_64" for m in range(28, 4, -1))
PLATFORMS: dict[Platform, PlatformSpec] = {
    Platform.LINUX_X64: PlatformSpec(
        pip_platforms=(
            *_MANYLINUX,
            "manylinux2014_x86_64",
            "manylinux2010_x86_64",
            "manylinux1_x86_64",
        ),
        extra=("pexpect>4.6",),
        drop=frozenset({"colorama"}),
    ),
    Platform.WINDOWS_X64: PlatformSpec(
        pip_platforms=("win_amd64",),
        extra=("colorama>=0.4.4",),
        drop=frozenset({"pexpect", "ptyprocess"}),
    ),
    Platform.MACOS_ARM64: PlatformSpec(
        pip_platforms=tuple(f"macosx_{v}_0_arm64" for v in range(15, 10, -1)),
        extra=("pexpect>4.6",),
        drop=frozenset({"colorama"}),
    ),
}


class BuildError(Exception):
    """A build step failed; the message says which and why."""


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


def _pip_platform_args(spec: PlatformSpec) -> list[str]:
    args = ["--only-binary=:all:", "--python-version", PYTHON_VERSION]
    for tag in spec.pip_platforms:
        args += ["--platform", tag]
    return args


def resolve_wheels(
    platform: Platform, requirements: list[str], *, work_dir: Path
) -> list[Wheel]:
    """Resolve the wheels to bundle for ``platform``.

    Args:
        platform: Target platform.
        requirements: Top-level requirements.
        work_dir: Scratch directory for pip's JSON report.

    Returns:
        The resolved wheels minus :data:`BLENDER_SHIPPED` and the platform's drops,
        sorted by name.

    Raises:
        BuildError: If pip fails or resolves something that is not a wheel.
    """
    spec = PLATFORMS[platform]
    report = work_dir / f"pip-report-{platform}.json"
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "install",
        "--dry-run",
        "--ignore-installed",
        "--quiet",
        "--disable-pip-version-check",
        "--report",
        str(report),
        *_pip_platform_args(spec),
        *requirements,
        *spec.extra,
    ]
    run_checked(cmd, what=f"resolve wheels for {platform}")
    data = json.loads(report.read_text())
    skip = BLENDER_SHIPPED | spec.drop
    wheels = []
    for item in data["install"]:
        name = canonical_name(item["metadata"]["name"])
        if name in skip:
            continue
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


def wheel_tag_problems(platform: Platform, filenames: list[str]) -> list[str]:
    """Wheels that Blender 5.1+ (CPython 3.13) on ``platform`` could not load.

    Args:
        platform: Target platform.
        filenames: Wheel file names.

    Returns:
        One message per unusable wheel (empty when all are fine).
    """
    problems = []
    for name in filenames:
        parts = name[: -len(".whl")].split("-")
        if len(parts) < 5:
            problems.append(f"{name}: not a wheel file name")
            continue
        pys, abis, plats = (t.split(".") for t in parts[-3:])
        py_ok = any(
            t in {"py3", "cp313"} or (t.startswith("cp3") and "abi3" in abis)
            for t in pys
        )
        abi_ok = any(t in {"none", "abi3", "cp313"} for t in abis)
        plat_ok = plats == ["any"] or any(
            t.startswith(_PLATFORM_TAG_PREFIXES[platform])
            and t.endswith(_PLATFORM_TAG_SUFFIXES[platform])
            for t in plats
        )
        if not (py_ok and abi_ok and plat_ok):
            problems.append(f"{name}: not for CPython 3.13 on {platform}")
    return problems


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def download_wheels(platform: Platform, wheels: list[Wheel], *, cache: Path) -> None:
    """Download the wheels missing from ``cache`` and check every sha256.

    Args:
        platform: Target platform (for pip's ``--platform`` tags).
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
            *_pip_platform_args(PLATFORMS[platform]),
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


def generated_manifest(text: str, platform: Platform, wheel_paths: list[str]) -> str:
    """Return the manifest text for one platform's build.

    Args:
        text: The committed blender_manifest.toml.
        platform: The single platform this build is for.
        wheel_paths: ``./wheels/<file>.whl`` paths, relative to the build root.

    Returns:
        The manifest with ``platforms = ["<platform>"]`` and a ``wheels`` list.

    Raises:
        BuildError: If the manifest has no one-line ``platforms = [...]`` entry, or
            already lists wheels.
    """
    if re.search(r"(?m)^wheels\s*=", text):
        raise BuildError(f"{MANIFEST_NAME} must not list wheels (the build adds them)")
    pattern = re.compile(r"(?m)^platforms\s*=\s*\[[^\]\n]*\]\s*$")
    if len(pattern.findall(text)) != 1:
        raise BuildError(f"{MANIFEST_NAME}: expected one line `platforms = [...]`")
    wheels = "".join(f'  "{p}",\n' for p in wheel_paths)
    block = f'platforms = ["{platform}"]\n\nwheels = [\n{wheels}]'
    return pattern.sub(lambda _m: block, text)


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
    ".ruff_cache",
    ".pytest_cache",
    ".hypothesis",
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
        if entry.name in _COPY_SKIP or entry.name.endswith((".zip", ".egg-info")):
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
    *,
    out_dir: Path,
    wheels_dir: Path,
    build_dir: Path,
    blender_ext: Path,
) -> Path:
    """Resolve, download, build and validate the zip of one platform.

    Args:
        platform: Target platform.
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
    log(f"=== {platform} ===")
    requirements = requirements_from_pyproject(REPO_ROOT / "pyproject.toml")
    build_dir.mkdir(parents=True, exist_ok=True)
    wheels = resolve_wheels(platform, requirements, work_dir=build_dir)
    if problems := wheel_tag_problems(platform, [w.filename for w in wheels]):
        raise BuildError("unusable wheels resolved:\n" + "\n".join(problems))
    for w in wheels:
        log(f"  {w.name} {w.version}: {w.filename}")
    cache = wheels_dir / str(platform)
    download_wheels(platform, wheels, cache=cache)

    stage = build_dir / f"src-{platform}"
    stage_sources(REPO_ROOT, stage)
    (stage / "wheels").mkdir()
    for w in wheels:
        _link_or_copy(cache / w.filename, stage / "wheels" / w.filename)
    manifest = (REPO_ROOT / MANIFEST_NAME).read_text()
    paths = [f"./wheels/{w.filename}" for w in wheels]
    (stage / MANIFEST_NAME).write_text(generated_manifest(manifest, platform, paths))
    wheel_mb = sum((cache / w.filename).stat().st_size for w in wheels) / 1e6
    log(f"{platform}: staged sources and {len(wheels)} wheels ({wheel_mb:.1f} MB)")

    out_dir.mkdir(parents=True, exist_ok=True)
    stamp = build_dir / f"out-{platform}"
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
        what=f"blender_ext build --split-platforms ({platform})",
    )
    zips = sorted(stamp.glob("*.zip"))
    if len(zips) != 1:
        raise BuildError(f"expected one zip from the build, got {zips}")
    zip_path = out_dir / zips[0].name
    if zip_path.exists():
        zip_path.unlink()
    shutil.move(zips[0], zip_path)
    run_checked(
        [*ext, "validate", str(zip_path)], what=f"blender_ext validate {zip_path.name}"
    )
    with zipfile.ZipFile(zip_path) as zf:
        names = zf.namelist()
    bad = [n for n in names if n.split("/", 1)[0] in _COPY_SKIP - {"wheels"}]
    if bad:
        raise BuildError(f"{zip_path.name} contains excluded paths: {bad[:5]}")
    size_mb = zip_path.stat().st_size / 1e6
    log(
        f"{platform}: {zip_path} = {size_mb:.1f} MB ({len(names)} entries), "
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
        help="print a JSON summary {platform: {zip, size_mb}} as the last line",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parse_args(argv)
    platforms = list(Platform) if args.platform == "all" else [Platform(args.platform)]
    summary: dict[str, dict[str, object]] = {}
    try:
        blender_ext = find_blender_ext()
        log(f"using {blender_ext}")
        for platform in platforms:
            zip_path = build_platform(
                platform,
                out_dir=args.out.resolve(),
                wheels_dir=args.wheels_dir.resolve(),
                build_dir=args.build_dir.resolve(),
                blender_ext=blender_ext,
            )
            summary[str(platform)] = {
                "zip": str(zip_path),
                "size_mb": round(zip_path.stat().st_size / 1e6, 1),
            }
    except BuildError as exc:
        print(f"[build_extension] ERROR: {exc}", file=sys.stderr, flush=True)
        return 1
    for platform, info in summary.items():
        log(f"{platform}: {info['size_mb']} MB  {info['zip']}")
    if args.json:
        print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
