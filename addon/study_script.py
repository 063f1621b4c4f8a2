"""TEMPORARY runner of ``focalgrid study`` (until ``cli/study.py`` replaces it).

``calib/commands/study.py`` runs this file as a script (``python study_script.py
...`` or ``blender -b -P study_script.py -- ...``): it loads the ``focalgrid``
package, maps the options onto :func:`study.make_config` and calls
:func:`study.run_study` with the Blender renderer. The option mapping is the old
``addon/study.py``'s ``config_from_args`` / ``main``, unchanged; it belongs to the
command line and moves there.

Only the standard library is imported at module level, so the file runs as a
script; :func:`_script_main` loads the package first.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path


def config_from_args(args):
    """A :class:`study.StudyConfig` from :func:`calib.commands.study.add_arguments`."""
    from ..calib.errors import InputError
    from ..study import STAGES, make_config

    stages = tuple(s.strip() for s in (args.stages or ",".join(STAGES)).split(","))
    bad = [s for s in stages if s not in STAGES]
    if bad:
        raise InputError(f"unknown stage(s) {bad}; choose from {list(STAGES)}")
    out = args.out or ("renders/verify/quick" if args.quick else "renders/verify")
    return make_config(
        out,
        quick=args.quick,
        stages=stages,
        trials=args.trials,
        samples=args.samples,
        render_seeds=getattr(args, "render_seeds", None),
        seed=args.seed,
        opencv=False if args.no_opencv else None,
        cache=Path(args.cache) if args.cache else None,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (the options after Blender's ``--``), run, print a summary."""
    import argparse

    from ..calib.commands.study import add_arguments
    from ..calib.errors import FocalgridError
    from ..study import run_study
    from .study_render import BlenderRenderer

    parser = argparse.ArgumentParser(
        prog="addon/study_script.py",
        description="The focalgrid verification study (renders, Monte Carlo, report).",
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        cfg = config_from_args(args)
        report = run_study(cfg, renderer=BlenderRenderer())
    except FocalgridError as exc:
        print(f"focalgrid study: error: {exc}", file=sys.stderr)
        return 2
    print(f"report: {cfg.out_dir / 'report.md'} ({report['seconds']:.0f} s)")
    return 1 if report["errors"] else 0


def _script_main() -> int:
    import importlib
    import importlib.util

    here = Path(__file__).resolve().parent
    spec = importlib.util.spec_from_file_location(
        "_focalgrid_verify_script", here / "verify.py"
    )
    vmod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = vmod  # dataclasses look their module up
    spec.loader.exec_module(vmod)  # stdlib only at module level
    argv = vmod._script_argv(list(sys.argv))
    pkg = vmod._load_package(False)
    runner = importlib.import_module(pkg.__name__ + ".addon.study_script")
    return runner.main(argv)


if __name__ == "__main__":
    sys.exit(_script_main())
