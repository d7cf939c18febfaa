"""Command-line parsing shared by every lbtrack command: one-line errors and checked numbers.

Every bad option ends in one line ``error: ...`` on stderr and exit code 2
(argparse's own format adds a usage block); the number types refuse NaN,
infinities and values outside their range by name.
"""

from __future__ import annotations

import argparse
import functools
import math
import pathlib
import sys

#: the errors that are the user's (bad input, a missing or unwritable file, too little memory): one line, exit 2.
#: Every project error class derives from one of these (ParameterError, WeightsError, NothingDetectable: ValueError).
USER_ERRORS = (ValueError, OSError, MemoryError)


class CommandParser(argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors are one line: ``error: MESSAGE (PROG --help)``."""

    def error(self, message):
        self.exit(2, f"error: {message} ({self.prog} --help)\n")


def _number(text: str, kind):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (frames, steps, counts)."""
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not >= 1")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (steps to take first, offsets)."""
    value = _number(text, int)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is not >= 0")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (rates, sizes)."""
    value = _number(text, float)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} is not > 0")
    return value


def finite_float(text: str) -> float:
    """A finite number (physical parameters; their ranges are checked by the model)."""
    return _number(text, float)


def probability(text: str) -> float:
    """A number in (0, 1] (confidence thresholds)."""
    value = _number(text, float)
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"{value} is not in (0, 1]")
    return value


def share(text: str) -> float:
    """A number in [0, 1) (a part of a whole that leaves some of the rest)."""
    value = _number(text, float)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not in [0, 1)")
    return value


class Renamed(argparse.Action):
    """An option's old spelling, hidden: sets the new option and says, on stderr, what it is now called.

    With ``value`` the old spelling is a flag that stands for that value (``--no-embedder``: ``--embedder
    off``); without, it takes the new option's argument (``--frames N``: ``--n-frames N``).
    """

    def __init__(self, option_strings, dest, value=None, new=None, **kwargs):
        if value is not None:
            kwargs["nargs"] = 0
        super().__init__(option_strings, dest, **kwargs)
        self.value, self.new = value, new

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"warning: {option_string} is now {self.new}; the old spelling goes in the next release", file=sys.stderr)
        setattr(namespace, self.dest, self.value if self.value is not None else values)


def checked(name: str, value, kind):
    """``value`` checked by one of the number types above, for the Python API: ValueError ``NAME: message``.

    The same rule and the same message as the option on a command line (``kind(str(value))``); a bool is no
    number here either.
    """
    try:
        if isinstance(value, bool):
            raise argparse.ArgumentTypeError(f"{value!r} is not a number")
        return kind(str(value))
    except argparse.ArgumentTypeError as exc:
        raise ValueError(f"{name}: {exc}") from None


def error_line(exc: BaseException) -> str:
    """One line for an expected error: its message, or for an OS error the file and what is wrong with it."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror.lower() if exc.strerror[:1].isupper() else exc.strerror}"
    return " ".join(str(exc).split()) or type(exc).__name__


def one_line_errors(main):
    """Decorate a command's ``main(argv)``: a user's error (USER_ERRORS) prints ``error: ...`` and returns 2,
    Ctrl-C returns 130; anything else is a bug and keeps its traceback."""

    @functools.wraps(main)
    def command(*args, **kwargs):
        try:
            return main(*args, **kwargs)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        except USER_ERRORS as exc:
            print(f"error: {error_line(exc)}", file=sys.stderr)
            return 2

    return command


def check_folder(path, what: str = "--out") -> pathlib.Path:
    """``path`` as a folder that can be made, checked before any work: ValueError when it, or the nearest
    of its parents that exists, is a file."""
    path = pathlib.Path(path)
    for existing in (path, *path.parents):
        if existing.exists():
            if not existing.is_dir():
                raise ValueError(f"{what} {path}: {existing} is a file, not a folder")
            break
    return path
