"""Argument types shared by the sub-commands (argparse ``type=`` callables)."""

from __future__ import annotations

import argparse
import math

__all__ = [
    "positive_int",
    "nonnegative_int",
    "nonnegative_float",
    "positive_float",
    "check_image_type",
]


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def check_image_type(path: str, *, field: str) -> None:
    """Refuse an image output whose suffix matplotlib cannot write (before any work starts).

    Raises
    ------
    InputError
        Naming the file, the option and the supported types.
    """
    from pathlib import Path

    from matplotlib.figure import Figure

    from secmarl.errors import InputError

    kinds = Figure().canvas.get_supported_filetypes()
    suffix = Path(path).suffix
    kind = suffix.lstrip(".").lower()
    if kind not in kinds:
        raise InputError(
            f"unsupported image type {suffix or '(none)'!r}; use one of {', '.join(sorted(kinds))}",
            file=path,
            field=field,
        )
    if kind == "pgf":  # matplotlib writes PGF through a LaTeX run: refuse it up front without one
        import shutil

        import matplotlib

        tex = matplotlib.rcParams["pgf.texsystem"]
        if shutil.which(tex) is None:
            raise InputError(
                f"a .pgf figure needs {tex} (matplotlib's pgf.texsystem), which is not on PATH; "
                "use .pdf or .svg, or install a TeX system",
                file=path,
                field=field,
            )
