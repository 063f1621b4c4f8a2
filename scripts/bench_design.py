"""Time ``focalgrid design`` with its fabrication error budget, against a tree
without it, side by side in one run.

Usage::

    .venv/bin/python scripts/bench_design.py [--before REV] [--repeat 7]

"before" is the code at ``REV`` (default: ``git merge-base HEAD main``), exported
with ``git archive`` and put first on ``PYTHONPATH``; "after" is this tree. Each
round runs, before then after, (1) the whole command ``focalgrid design --out F``
in a fresh process (wall and CPU of the child) and (2) in one process the design
of the default camera and its JSON (``design_pattern`` + ``to_json``), and the
tolerances alone (``fabrication_tolerances``). Writes ``benchmarks/design.json``
and ``benchmarks/design.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Run in a child: the design and its JSON, repeated; one line of JSON out.
INPROC = """
import json, time
t0 = time.process_time()
from focalgrid.calib.pattern import DesignParams, default_camera, design_pattern
imp = time.process_time() - t0
cam, lens, sensor = default_camera()
out = {"import_cpu_s": imp, "design_json_cpu_s": [], "tolerances_cpu_s": []}
for _ in range(REPEAT):
    t = time.process_time()
    d = design_pattern(DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor))
    d.to_json()
    out["design_json_cpu_s"].append(time.process_time() - t)
    try:
        from focalgrid.calib.pattern import fabrication_tolerances
    except ImportError:
        continue
    t = time.process_time()
    fabrication_tolerances(d)
    out["tolerances_cpu_s"].append(time.process_time() - t)
print(json.dumps(out))
"""


def export_tree(rev: str, dest: Path) -> Path:
    """``git archive REV`` unpacked as ``dest/focalgrid`` (importable from dest)."""
    pkg = dest / "focalgrid"
    pkg.mkdir(parents=True)
    data = subprocess.run(
        ["git", "archive", rev], cwd=ROOT, capture_output=True, check=True
    ).stdout
    tar = dest / "tree.tar"
    tar.write_bytes(data)
    with tarfile.open(tar) as t:
        t.extractall(pkg, filter="data")
    return dest


def _env(path: Path | None) -> dict:
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = str(path) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def time_command(path: Path | None, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of ``focalgrid design --out out`` in a child."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "focalgrid.cli", "design", "--out", str(out)],
        env=_env(path),
        check=True,
        capture_output=True,
        cwd=tempfile.gettempdir(),
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def in_process(path: Path | None, repeat: int) -> dict:
    r = subprocess.run(
        [sys.executable, "-c", INPROC.replace("REPEAT", str(repeat))],
        env=_env(path),
        check=True,
        capture_output=True,
        text=True,
        cwd=tempfile.gettempdir(),
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default=None, help="the tree to compare with")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    rev = args.before or subprocess.run(
        ["git", "merge-base", "HEAD", "main"], cwd=ROOT, capture_output=True,
        text=True, check=True,
    ).stdout.strip()  # fmt: skip
    res = {"before": {"wall": [], "cpu": []}, "after": {"wall": [], "cpu": []}}
    with tempfile.TemporaryDirectory() as tmp:
        base = export_tree(rev, Path(tmp) / "before")
        trees = {"before": base, "after": None}
        for _ in range(args.repeat):
            for side, path in trees.items():
                w, c = time_command(path, Path(tmp) / f"{side}.json")
                res[side]["wall"].append(round(w, 3))
                res[side]["cpu"].append(round(c, 3))
        for side, path in trees.items():
            res[side]["in_process"] = in_process(path, args.repeat)
        sizes = {s: (Path(tmp) / f"{s}.json").stat().st_size for s in trees}
    med = statistics.median
    out = {
        "what": "focalgrid design --out F (default camera), before/after the "
        "fabrication error budget, interleaved in one run",
        "before": rev,
        "repeat": args.repeat,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared), "
        f"Python {platform.python_version()}",
        "load_average_1min": round(os.getloadavg()[0], 2),
        "design_json_bytes": sizes,
        **res,
        "median": {
            s: {
                "command_wall_s": med(res[s]["wall"]),
                "command_cpu_s": med(res[s]["cpu"]),
                "design_json_cpu_ms": 1e3
                * med(res[s]["in_process"]["design_json_cpu_s"]),
                "tolerances_cpu_ms": (
                    1e3 * med(res[s]["in_process"]["tolerances_cpu_s"])
                    if res[s]["in_process"]["tolerances_cpu_s"]
                    else None
                ),
            }
            for s in trees
        },
    }
    (ROOT / "benchmarks" / "design.json").write_text(json.dumps(out, indent=2) + "\n")
    m = out["median"]
    b, a = m["before"], m["after"]
    md = [
        "# focalgrid design: the cost of the fabrication error budget",
        "",
        f"`scripts/bench_design.py`, {args.repeat} interleaved rounds, "
        f"{out['machine']}, load average {out['load_average_1min']}; before = "
        f"`{rev[:10]}`.",
        "",
        "| | before | after |",
        "| --- | --- | --- |",
        f"| `focalgrid design --out F`: wall (median) "
        f"| {b['command_wall_s']:.2f} s | {a['command_wall_s']:.2f} s |",
        f"| the same: CPU of the process (median) "
        f"| {b['command_cpu_s']:.2f} s | {a['command_cpu_s']:.2f} s |",
        f"| in one process: `design_pattern` + `to_json` (CPU, median) "
        f"| {m['before']['design_json_cpu_ms']:.0f} ms "
        f"| {m['after']['design_json_cpu_ms']:.0f} ms |",
        f"| of which `fabrication_tolerances` (CPU, median) | – "
        f"| {m['after']['tolerances_cpu_ms']:.0f} ms |",
        f"| design JSON size | {sizes['before']} B | {sizes['after']} B |",
        "",
    ]
    (ROOT / "benchmarks" / "design.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
