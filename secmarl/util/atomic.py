"""Atomic file output: write to a temporary file beside the target, then rename.

Every file secmarl writes (rollouts, plots, GIFs, models, reports) goes through
:func:`atomic_path`, so a failure never leaves a half-written output behind.  The final file gets
the permissions a plain ``open(path, "w")`` would give (``0o666`` minus the umask), not the
owner-only mode of :func:`tempfile.mkstemp`.

Symlink policy (``docs/formats.md``, "Output files"): an output path that is a symlink is
written *through*: the link's target is replaced (atomically, in the target's folder) and the
link is kept, as a shell's ``>`` would do.  A target that exists but is not a regular file (a
folder, a device, a FIFO) is refused with :class:`~secmarl.errors.OutputError`, and so is an
output that is one of the command's inputs (:func:`check_output`, called by the CLI before any
work starts).

Examples
--------
>>> import pathlib, tempfile
>>> out = pathlib.Path(tempfile.mkdtemp()) / "hello.txt"
>>> with atomic_path(out) as tmp:
...     _ = tmp.write_text("hi")
>>> out.read_text()
'hi'
>>> check_output(out, inputs=[out], field="--rollout")
Traceback (most recent call last):
...
secmarl.errors.OutputError: ...hello.txt: --rollout: is also an input of this command ...refusing...
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from secmarl.errors import OutputError

__all__ = ["atomic_path", "check_output", "final_target"]


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def final_target(path: str | os.PathLike) -> Path:
    """The file an output path really writes: the symlink's target (followed), else the path.

    Raises
    ------
    OutputError
        The target exists and is not a regular file.
    """
    p = Path(path)
    try:
        target = Path(os.path.realpath(p)) if p.is_symlink() else p
        st = target.stat()
    except FileNotFoundError:
        return target
    except (OSError, ValueError) as err:
        raise OutputError(f"cannot use as an output ({_why(err)})", file=str(path)) from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError("is a folder, not a file: give a file name", file=str(path))
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            "is not a regular file (a device, FIFO or socket): refused as an output",
            file=str(path),
        )
    return target


def _why(err: BaseException) -> str:
    return getattr(err, "strerror", None) or str(err)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_output(
    path: str | os.PathLike,
    *,
    inputs: Iterable[str | os.PathLike | None] = (),
    field: str | None = None,
) -> Path:
    """Validate an output file before the work starts; returns the file that will be written.

    Checks: not a folder (nor a name ending in ``/``), not a non-regular file, not one of
    ``inputs`` (after following symlinks), and its folder exists and is writable.

    Raises
    ------
    OutputError
        Naming the path and ``field`` (the option, e.g. ``--rollout``).
    """
    text = os.fspath(path)
    where = {"file": text, "field": field}
    try:
        is_dir = Path(text).is_dir()
    except (OSError, ValueError) as err:  # too long for the file system, a NUL byte
        raise OutputError(f"cannot be a file name ({_why(err)})", **where) from None
    if text.endswith(("/", os.sep)) or is_dir:
        raise OutputError("is a folder, not a file: give a file name", **where)
    try:
        target = final_target(text)
    except OutputError as err:
        raise OutputError(err.message, **where) from None
    for other in inputs:
        if other is not None and Path(other).exists() and _same_file(target, Path(other)):
            raise OutputError(
                f"is also an input of this command ({os.fspath(other)}); refusing to overwrite it",
                **where,
            )
    folder = target.parent
    if not folder.is_dir():
        raise OutputError(f"the folder {str(folder)!r} does not exist", **where)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"the folder {str(folder)!r} is not writable", **where)
    return target


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success it replaces ``path``.

    Parameters
    ----------
    path
        The final file.  Its folder is created if missing.  A symlink is written through (its
        target is replaced); a non-regular target is refused.
    suffix
        Suffix of the temporary file (some writers pick the format from it); defaults to the
        final file's suffix.

    Raises
    ------
    OutputError
        The target is not a regular file, or its folder cannot be created or written.
    """
    given = Path(path)
    path = final_target(given)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(
            prefix=f".{path.name}.",
            suffix=path.suffix if suffix is None else suffix,
            dir=path.parent,
        )
    except OSError as err:
        raise OutputError(
            f"cannot write in {str(path.parent)!r} ({err.strerror})", file=str(given)
        ) from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
