"""Helpers shared by the subcommands: the error path (one line on stderr and exit
status 2 for every failure a user or their machine causes), argument types
(finite numbers, camera, sizes, points), progress on stderr, outputs written as
one step, option forwarding, and running the command line in a Blender binary or
the installed copy."""

from __future__ import annotations

import argparse
import errno
import math
import os
import signal
import subprocess
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from ..calib.core import FocalgridError, InputError

# ------------------------------------------------------------ argument parsing


class Parser(argparse.ArgumentParser):
    """argparse with the command line's error: one line, ``focalgrid COMMAND:
    error: ...`` and exit status 2, without the usage block (``--help`` has it).
    Unrecognised arguments are reported by the subcommand they were given to."""

    commands: dict[str, argparse.ArgumentParser]

    def error(self, message: str):
        """Print one line and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} -h)\n")

    def parse_args(self, args=None, namespace=None):
        """As argparse's, with an unrecognised argument reported by its
        subcommand's parser (``focalgrid design: error: ...``)."""
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            sub = getattr(self, "commands", {}).get(getattr(ns, "command", None), self)
            sub.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns


def one_line(message: object) -> str:
    """``message`` on one line (newlines and runs of spaces made one space)."""
    return " ".join(str(message).split())


#: An integer option may have at most this many digits (Python refuses to
#: convert 4300 and more, and nothing the options count comes near 20).
MAX_OPTION_DIGITS = 20


def finite_float(text: str) -> float:
    """An option's number: refuses empty text, NaN and infinities."""
    t = str(text).strip()
    if not t:
        raise argparse.ArgumentTypeError("needs a number, got an empty value")
    try:
        v = float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"needs a finite number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """:func:`finite_float` above zero."""
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def whole_int(text: str) -> int:
    """An option's whole number (at most :data:`MAX_OPTION_DIGITS` digits)."""
    t = str(text).strip()
    if not t:
        raise argparse.ArgumentTypeError("needs a whole number, got an empty value")
    if len(t.lstrip("+-")) > MAX_OPTION_DIGITS:
        raise argparse.ArgumentTypeError(
            f"needs a whole number of at most {MAX_OPTION_DIGITS} digits"
        )
    try:
        return int(t)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"needs a whole number, got {text!r}"
        ) from None


def positive_int(text: str) -> int:
    """:func:`whole_int` of at least 1."""
    v = whole_int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return v


def nonempty_text(text: str) -> str:
    """An option's text: refuses an empty (or all-blank) value."""
    if not str(text).strip():
        raise argparse.ArgumentTypeError(
            "is empty: give a value or leave the option out"
        )
    return text


def nonempty_path(text: str) -> Path:
    """:func:`nonempty_text` as a path."""
    return Path(nonempty_text(text))


def _refusing_empty(kind):
    """``kind`` (an option's own type) after :func:`nonempty_text`."""

    def convert(text):
        return kind(nonempty_text(text))

    convert.__name__ = getattr(kind, "__name__", "value")
    return convert


class _StoreOnce(argparse._StoreAction):
    """An option that takes one value and may be given once: a second value is
    an error, not silently the one used."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given", {})
        if self.dest in given:
            raise argparse.ArgumentError(
                self,
                f"given twice ({given[self.dest]!r} and {values!r}): give it once",
            )
        given[self.dest] = values
        super().__call__(parser, namespace, values, option_string)


#: The types every option of that type gets (:func:`harden`).
_HARDENED = {
    float: finite_float,
    int: whole_int,
    None: nonempty_text,
    str: nonempty_text,
}


def harden(parser: argparse.ArgumentParser) -> None:
    """Make every option of ``parser`` (and its subcommands) refuse hostile
    values, whatever its module declared: a float option refuses NaN, infinities
    and empty text, an integer option more than :data:`MAX_OPTION_DIGITS` digits,
    a text or path option an empty value; and an option that takes one value
    may be given once."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                harden(sub)
            continue
        if action.nargs == 0:
            continue
        kind = action.type
        if kind in _HARDENED:
            action.type = _HARDENED[kind]
        elif kind is Path:
            action.type = nonempty_path
        elif kind not in _HARDENED.values() and kind not in (
            nonempty_path,
            positive_float,
            positive_int,
        ):
            action.type = _refusing_empty(kind)
        if type(action) is argparse._StoreAction:
            action.__class__ = _StoreOnce


# ------------------------------------------------------------ progress, notes

#: Whether a progress line without its end (a carriage-return bar) is on stderr.
_open_line = [False]
#: Notes for the user, printed on stderr once the command has succeeded.
_notes: list[str] = []


def wants_progress(args: argparse.Namespace) -> bool:
    """Progress is shown on stderr when it is a terminal, or with ``--progress``;
    never with ``--quiet``."""
    if getattr(args, "quiet", False):
        return False
    if getattr(args, "progress", False):
        return True
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class Progress:
    """Progress on stderr by :func:`wants_progress`: whole lines (:meth:`line`)
    or one bar redrawn in place (:meth:`bar`, ended by :meth:`end`). An error
    line never lands after a half-drawn bar (:func:`end_progress_line`)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.on = wants_progress(args)

    def line(self, text: str) -> None:
        """A whole line of progress."""
        if self.on:
            end_progress_line(erase=False)
            _stderr(text + "\n")

    def bar(self, text: str) -> None:
        """Redraw the bar in place (no line end)."""
        if self.on:
            _stderr("\r" + text)
            _open_line[0] = True

    def end(self) -> None:
        """End the bar's line."""
        end_progress_line(erase=False)


def _stderr(text: str) -> None:
    try:
        sys.stderr.write(text)
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def end_progress_line(*, erase: bool = True) -> None:
    """End a half-drawn progress bar: erased on a terminal when ``erase``
    (before an error line), else ended with a newline."""
    if not _open_line[0]:
        return
    _open_line[0] = False
    tty = False
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError, OSError):
        pass
    _stderr("\r\x1b[K" if erase and tty else "\n")


def note(text: str) -> None:
    """A note for the user (e.g. an option that does not apply), printed on
    stderr after the command succeeds; an error replaces it."""
    _notes.append(one_line(text))


# ------------------------------------------------------------ the error path


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that cleanup runs as for Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


class _ClosedStream:
    """Standard output when the process was started with it closed: writing to
    it is an error (one line, exit 2), not a silent loss."""

    def write(self, text: str) -> int:
        raise OSError(errno.EBADF, "the standard output is closed")

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def guard_streams() -> None:
    """Prepare the standard streams: no encoding error on an ASCII terminal
    (the output has Greek letters and ±), and a closed stdout reported."""
    if sys.stdout is None:
        sys.stdout = _ClosedStream()
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="backslashreplace")
            except (OSError, ValueError):
                pass


def os_error_message(exc: OSError) -> str:
    """The one line of an operating-system error no helper has described."""
    from ..calib.core import describe_os_error

    why = describe_os_error(exc)
    if exc.filename is not None:
        return f"{exc.filename}: {why}"
    if exc.errno in (errno.EPIPE, errno.EBADF, errno.ENOSPC, errno.EFBIG):
        return f"cannot write the standard output: {why}"
    return why


def _silence_stdout() -> None:
    """Flush stdout; when that fails (a closed pipe, a full disk), point its
    descriptor at the null device so that the exit's own flush cannot fail."""
    try:
        sys.stdout.flush()
        return
    except (OSError, ValueError, AttributeError):
        pass
    try:
        fd = sys.stdout.fileno()
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    except (OSError, ValueError, AttributeError):
        pass


def fail(command: str | None, message: object, status: int = 2) -> int:
    """Print ``focalgrid COMMAND: error: MESSAGE`` (one line) and return
    ``status``; a half-drawn progress bar is erased first and pending notes
    dropped."""
    end_progress_line()
    _notes.clear()
    _silence_stdout()
    name = f"focalgrid {command}" if command else "focalgrid"
    _stderr(f"{name}: error: {one_line(message)}\n")
    return status


def _stopped(command: str, how: str, status: int) -> int:
    end_progress_line()
    _notes.clear()
    _silence_stdout()
    _stderr(f"focalgrid {command}: {how}\n")
    return status


def run_command(args: argparse.Namespace) -> int:
    """Run the parsed subcommand through the one error path.

    Returns the command's status (0 done, 1 a check failed); 2 and one line on
    stderr for a :class:`FocalgridError`, an operating-system error (a full disk,
    a read-only folder, a closed pipe) or memory running out; 130 on Ctrl-C and
    143 on SIGTERM, after the command's cleanup ran. Anything else is a bug and
    keeps its traceback. numpy's RuntimeWarnings (overflow on hostile values)
    are not shown: the checks that follow report what matters, in one line.
    """
    from ..calib.core import set_max_pixels

    command = args.command
    _notes.clear()
    previous = _install(signal.SIGTERM, _on_sigterm)
    forced = os.environ.get("FOCALGRID_PROGRESS")
    if getattr(args, "progress", False):
        os.environ["FOCALGRID_PROGRESS"] = "1"  # (for the study's bars, too)
    try:
        set_max_pixels(getattr(args, "max_pixels", None))
        check_outputs(args)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            status = int(args._run(args) or 0)
        end_progress_line(erase=False)
        sys.stdout.flush()
    except FocalgridError as exc:
        return fail(command, exc)
    except OSError as exc:
        if exc.errno is None:
            raise
        return fail(command, os_error_message(exc))
    except MemoryError:
        return fail(
            command,
            "out of memory: the input is too large for this machine (for images, "
            "see --max-pixels)",
        )
    except KeyboardInterrupt:
        return _stopped(command, "interrupted", 130)
    except Terminated:
        return _stopped(command, "terminated", 143)
    except Exception as exc:
        # a signal that landed inside an extension's import or a callback
        # arrives wrapped (ImportError: initialization failed, from Terminated)
        cause = _signal_cause(exc)
        if cause is None:
            raise
        return _stopped(command, *cause)
    finally:
        _install(signal.SIGTERM, previous)
        set_max_pixels(None)
        if forced is None:
            os.environ.pop("FOCALGRID_PROGRESS", None)
    for text in _notes:
        _stderr(f"focalgrid {command}: note: {text}\n")
    _notes.clear()
    return status


def _signal_cause(exc: BaseException) -> tuple[str, int] | None:
    """("terminated", 143) or ("interrupted", 130) when ``exc`` was caused by
    SIGTERM or Ctrl-C (through its chain of causes), else None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, Terminated):
            return ("terminated", 143)
        if isinstance(exc, KeyboardInterrupt):
            return ("interrupted", 130)
        exc = exc.__cause__ or exc.__context__
    return None


def _install(signum, handler):
    """Set a signal's handler in the main thread; the previous one (None
    elsewhere, where nothing is changed)."""
    if handler is None:
        return None
    try:
        return signal.signal(signum, handler)
    except (ValueError, OSError):  # not the main thread
        return None


# ------------------------------------------------------------ outputs


#: (command, option's dest) -> what the output is: a "file", an "image" (an
#: overlay: an ending OpenCV writes), a "plot" (an ending matplotlib writes) or a
#: "folder". Checked before the command's work (:func:`check_outputs`).
OUTPUTS: dict[tuple[str, str], str] = {
    ("calibrate", "overlay"): "image",
    ("calibrate", "per_frame"): "file",
    ("design", "out"): "file",
    ("design", "plot"): "plot",
    ("theory", "plot"): "folder",
    ("lens", "out"): "file",
    ("fabricate", "out"): "folder",
    ("demo", "out"): "folder",
    ("verify", "out"): "folder",
    ("study", "out"): "folder",
}


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse the command's output paths before any work (so that an hour of
    work is not lost to a typo): a file output that is a folder, or whose folder
    is a file; an overlay or a figure whose ending cannot be written; a folder
    output that is a file; two outputs on one path.

    Raises:
        InputError: the first problem, naming the option.
    """
    from ..calib.core import check_output_path

    seen: dict[str, str] = {}
    inputs = _input_paths(args)
    for text in getattr(args, "export", None) or ():
        _not_an_input(str(text).partition("=")[2].strip(), "--export", inputs)
    for (command, dest), kind in OUTPUTS.items():
        value = getattr(args, dest, None) if args.command == command else None
        if value is None:
            continue
        option = "--" + dest.replace("_", "-")
        path = Path(value)
        if kind == "folder":
            if path.exists() and not path.is_dir():
                raise InputError(f"{option} {path} exists and is not a folder")
            continue
        check_output_path(path, option)
        _not_an_input(path, option, inputs)
        key = os.path.abspath(path)
        if key in seen:
            raise InputError(f"{seen[key]} and {option} name the same file {path}")
        seen[key] = option
        if kind == "image":
            from ..calib.overlay import overlay_format

            overlay_format(path)
        elif kind == "plot":
            from ..calib.pattern import plot_format

            plot_format(path)


#: The options that name input files.
_INPUTS = ("image", "photos", "camera_file", "principal_point", "design")


def _input_paths(args: argparse.Namespace) -> list[Path]:
    """The existing files the command reads (its images, camera file, design)."""
    out = []
    for dest in _INPUTS:
        value = getattr(args, dest, None)
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, (str, os.PathLike)) and str(v).strip():
                try:
                    if Path(v).is_file():
                        out.append(Path(v))
                except (OSError, ValueError):
                    pass
    return out


def _not_an_input(path, option: str, inputs: list[Path]) -> None:
    """Refuse an output that would replace one of the command's inputs (an
    overlay written over the photo it is drawn on)."""
    if not str(path).strip():
        return
    try:
        if not Path(path).exists():
            return
        for inp in inputs:
            if os.path.samefile(path, inp):
                raise InputError(
                    f"{option} {path} is one of the command's inputs; it would be "
                    "replaced: write elsewhere"
                )
    except OSError:
        return


def commit_outputs(items, *, make_parents: bool = False) -> list[Path]:
    """Write a command's output files as one step, after its report: stdout is
    flushed first (a closed or full stdout fails before any file is written),
    then every file goes beside its path and is renamed into place together
    (:func:`~..calib.core.write_files_atomic`), so a failure leaves no new file
    and no changed one.

    Args:
        items (Iterable[tuple[path, str | bytes]]): the files.
        make_parents (bool): create missing folders (removed on failure).
    """
    from ..calib.core import write_files_atomic

    items = list(items)
    if not items:
        return []
    sys.stdout.flush()
    return write_files_atomic(items, make_parents=make_parents)


#: The largest frame side ``--resolution`` takes: Blender's largest render.
MAX_RESOLUTION_PX = 65536


def parse_resolution(text: str) -> tuple[int, int]:
    """``"1920x1080"`` -> (1920, 1080); raises InputError (at least 16x16)."""
    from ..calib.core import parse_pair

    w, h = parse_pair(
        str(text), int, f"resolution must look like 1920x1080, got {text!r}"
    )
    if w < 16 or h < 16:
        raise InputError(f"resolution must be at least 16x16, got {text!r}")
    if w > MAX_RESOLUTION_PX or h > MAX_RESOLUTION_PX:
        raise InputError(
            f"resolution must be at most {MAX_RESOLUTION_PX} px a side (Blender's "
            f"largest frame), got {text!r}"
        )
    return w, h


def resolution_arg(text: str) -> tuple[int, int]:
    """:func:`parse_resolution` for argparse's ``type=`` (its message, exit 2)."""
    try:
        return parse_resolution(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_point(text: str) -> tuple[float, float]:
    """'960.5,540' -> (960.5, 540.0)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a point must look like X,Y (pixels), got {text!r}"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"a point must be finite, got {text!r}")
    return x, y


def add_camera_arguments(p: argparse.ArgumentParser) -> None:
    """Camera options: --lens/--sensor-* or --focal-px, --resolution, --principal-point.

    Args:
        p (ArgumentParser): the subcommand's parser.
    """
    g = p.add_argument_group("camera (defaults: 35 mm lens, 36 mm sensor, 1920x1080)")
    g.add_argument(
        "--lens", type=positive_float, metavar="MM", help="lens focal length (mm)"
    )
    g.add_argument(
        "--sensor-width",
        type=positive_float,
        default=36.0,
        metavar="MM",
        help="sensor width (mm). Default 36",
    )
    g.add_argument(
        "--sensor-height",
        type=positive_float,
        default=24.0,
        metavar="MM",
        help="sensor height (mm), for --sensor-fit VERTICAL. Default 24",
    )
    g.add_argument(
        "--sensor-fit",
        choices=("AUTO", "HORIZONTAL", "VERTICAL"),
        default="AUTO",
        help="Blender's sensor fit. Default AUTO",
    )
    g.add_argument(
        "--focal-px",
        type=positive_float,
        metavar="PX",
        help="focal length in pixels (instead of --lens)",
    )
    g.add_argument(
        "--resolution",
        type=resolution_arg,
        default=(1920, 1080),
        metavar="WxH",
        help="frame size in pixels. Default 1920x1080",
    )
    g.add_argument(
        "--principal-point",
        type=parse_point,
        metavar="X,Y",
        help="principal point (pixels). Default: the frame centre",
    )


def add_process_arguments(p: argparse.ArgumentParser, *, kerf: bool = True) -> None:
    """The maker's process: --process, --nozzle-mm, --kerf-mm, --dpi, --adapt.

    Args:
        p (ArgumentParser): the subcommand's parser.
        kerf (bool): add --kerf-mm (``focalgrid fabricate`` has its own, which
            also sets the light box's kerf compensation).
    """
    g = p.add_argument_group(
        "process (the narrowest stroke must be at least the smallest feature)"
    )
    g.add_argument(
        "--process",
        choices=("fdm", "laser", "print"),
        help="how the pattern is made: fdm (nozzle), laser (kerf), print (dpi)",
    )
    g.add_argument(
        "--nozzle-mm",
        type=positive_float,
        default=0.4,
        metavar="MM",
        help="FDM nozzle width, the smallest fdm feature. Default 0.4",
    )
    if kerf:
        g.add_argument(
            "--kerf-mm",
            type=positive_float,
            default=0.15,
            metavar="MM",
            help="laser kerf (engraved line width), the smallest laser feature. "
            "Default 0.15",
        )
    g.add_argument(
        "--dpi",
        type=positive_float,
        default=300.0,
        metavar="DPI",
        help="printer resolution; the smallest print feature is 2 dots. Default 300",
    )
    g.add_argument(
        "--adapt",
        choices=("plate", "strokes"),
        help="when a stroke is too narrow: enlarge the plate (and the distance) or "
        "widen the strokes. Default: refuse",
    )


def limits_from_args(args: argparse.Namespace):
    """The :class:`~..calib.pattern.MakerLimits` of the flags, or None."""
    from ..calib.pattern import MakerLimits

    if args.process is None:
        if args.adapt is not None:
            raise InputError("--adapt needs --process fdm, laser or print")
        return None
    return MakerLimits(
        args.process, nozzle_mm=args.nozzle_mm, kerf_mm=args.kerf_mm, dpi=args.dpi
    )


def camera_from_args(args: argparse.Namespace):
    """Build (Camera, lens_mm | None, sensor_width_mm | None) from the options."""
    from ..calib.camera import Camera, blender_intrinsics

    w, h = args.resolution
    if args.focal_px is not None and args.lens is not None:
        raise InputError("give --lens or --focal-px, not both")
    if args.focal_px is not None:
        _check_focal(args.focal_px, w, h, "--focal-px")
        return Camera(args.focal_px, w, h, args.principal_point), None, None
    lens = 35.0 if args.lens is None else args.lens
    intr = blender_intrinsics(
        lens,
        args.sensor_width,
        w,
        h,
        sensor_height_mm=args.sensor_height,
        sensor_fit=args.sensor_fit,
    )
    _check_focal(intr.fx, w, h, "--lens")
    cam = Camera(intr.fx, w, h, args.principal_point)
    return cam, lens, args.sensor_width


#: A focal length may be at most this many times the frame's longer side (a
#: field of view of 0.06 degrees; a 2000 mm lens on a 6 mm sensor is 330).
MAX_FOCAL_PER_SIDE = 1000.0


def _check_focal(focal_px: float, w: int, h: int, option: str) -> None:
    if not focal_px <= MAX_FOCAL_PER_SIDE * max(w, h):
        raise InputError(
            f"{option}: a focal length of {focal_px:.4g} px is more than "
            f"{MAX_FOCAL_PER_SIDE:g} times the {w}x{h} frame's longer side (a field "
            "of view under 0.06 degrees): check the lens and the sensor size"
        )


def forward_argv(
    args: argparse.Namespace, table: list[tuple[str, str, str]]
) -> list[str]:
    """The script options that reproduce ``args``.

    Args:
        args (Namespace): the parsed options.
        table (list): (option, dest, kind) rows; kind is "flag" or "value".

    Returns:
        list[str]: e.g. ["--lens", "35", "--json"].
    """
    out: list[str] = []
    for opt, dest, kind in table:
        v = getattr(args, dest, None)
        if kind == "flag":
            if v:
                out.append(opt)
        elif v is not None:
            out += [opt, str(v)]
    return out


#: The script a Blender binary runs: ``blender -b -P BLENDER_ENTRY -- COMMAND ...``.
BLENDER_ENTRY = Path(__file__).resolve().with_name("blender_entry.py")


def blender_command(blender: str, argv: list[str]) -> list[str]:
    """The command line running ``focalgrid ARGV`` inside the Blender binary
    ``blender`` (``blender -b -P cli/blender_entry.py -- ARGV``)."""
    return [blender, "-b", "-P", str(BLENDER_ENTRY), "--", *argv]


def run_in_blender(blender: str, argv: list[str]) -> int:
    """Run ``focalgrid ARGV`` in the Blender binary ``blender``; its exit status."""
    return subprocess.run(blender_command(blender, argv), check=False).returncode


def is_installed_copy() -> bool:
    """True when this command line is the installed extension's
    (``bl_ext.<repo>.focalgrid.cli``)."""
    return __package__.startswith("bl_ext.")


def run_installed(argv: list[str], command: str) -> int:
    """Run ``focalgrid ARGV`` with the installed extension's copy of the package
    (``--use-installed``) in this process; its exit status (1 and one line on
    stderr when there is none)."""
    from .blender_entry import installed_package, run_cli

    package = installed_package()
    if package is None:
        print(
            f"focalgrid {command}: error: no installed bl_ext.*.focalgrid",
            file=sys.stderr,
        )
        return 1
    return run_cli(package, argv)


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Every long option of ``parser`` and its subcommands that takes exactly one
    value (``nargs`` unset)."""
    out: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= _value_options(sub)
        elif action.nargs is None and action.option_strings:
            out |= {s for s in action.option_strings if s.startswith("--")}
    return out


def join_negative_values(
    parser: argparse.ArgumentParser, argv: Sequence[str]
) -> list[str]:
    """``--distortion -0.27,-0.04`` -> ``--distortion=-0.27,-0.04``.

    argparse reads a value that starts with ``-`` and is not a plain number (a list
    such as ``-0.27,-0.04`` or ``-3,5``) as an option, so the space form of an
    option given a negative first value fails with "expected one argument". Joining
    the option and a value that starts with a minus followed by a digit or a point
    makes both forms work for every option that takes one value.
    """
    import re

    takes_value = _value_options(parser)
    negative = re.compile(r"^-(\d|\.\d)")
    args = list(argv)
    out: list[str] = []
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--":
            out.extend(args[i:])
            break
        if a in takes_value and i + 1 < len(args) and negative.match(args[i + 1]):
            out.append(f"{a}={args[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


#: glibc's mallopt parameters and the values :func:`keep_freed_memory` sets:
#: freed memory is kept until 1 GiB is free at the top of the heap, and blocks
#: up to 32 MiB (glibc's largest threshold) come from the heap, not a fresh map.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_TRIM_BYTES, _MMAP_BYTES = 1 << 30, 1 << 25


def keep_freed_memory() -> bool:
    """Have this process's allocator keep the memory it frees (glibc on Linux
    only; elsewhere nothing changes). Returns whether it was set.

    By default glibc hands large freed blocks back to the kernel and maps each
    large block afresh, so a calibration's numpy temporaries (several MB each,
    allocated and freed every frame) are faulted in page by page again on every
    frame of a video: about a sixth of a streamed 1920x1080 frame's time on the
    machines measured (``benchmarks/speed.md``). Kept, they are reused. The
    price is that the process holds on to its peak memory (a few hundred MB on
    4K frames) until it exits, which suits a command that runs and ends; a
    long-lived host (Blender) is left to its own settings."""
    import ctypes
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    trim = mallopt(_M_TRIM_THRESHOLD, _TRIM_BYTES)
    mmap = mallopt(_M_MMAP_THRESHOLD, _MMAP_BYTES)
    return bool(trim and mmap)


def add_run_arguments(p: argparse.ArgumentParser, *, images: bool = False) -> None:
    """The options every subcommand has: ``--progress`` (and, for the commands
    that read images, ``--max-pixels``)."""
    have = {s for a in p._actions for s in a.option_strings}
    if "--progress" not in have:
        p.add_argument(
            "--progress",
            action="store_true",
            help="show progress on stderr even when it is not a terminal "
            "(default: only on a terminal; --quiet, where a command has it, wins)",
        )
    if images and "--max-pixels" not in have:
        from ..calib.core import DEFAULT_MAX_PIXELS

        p.add_argument(
            "--max-pixels",
            type=pixel_count,
            default=None,
            metavar="N",
            help="refuse images (and video frames) of more pixels than this, read "
            "from the file's header before decoding (default "
            f"{DEFAULT_MAX_PIXELS // 1_000_000}M, about 1.6 GB of memory; e.g. "
            "300M or 3e8); see docs/errors.md",
        )


def pixel_count(text: str) -> int:
    """``--max-pixels``: a positive count, ``300000000``, ``3e8`` or ``300M``."""
    t = nonempty_text(text).strip().upper().removesuffix("P")
    scale = 1
    if t.endswith("M"):
        t, scale = t[:-1], 1_000_000
    v = finite_float(t) * scale
    if not (v >= 1 and v == int(v)):
        raise argparse.ArgumentTypeError(
            f"needs a positive pixel count such as 300M, got {text!r}"
        )
    return int(v)
