"""Atomic file output: write to a temporary file beside the target, then rename.

Every file secmarl writes (rollouts, plots, GIFs, models, reports) goes through
:func:`atomic_path`, so a failure never leaves a half-written output behind.  The final file gets
the permissions a plain ``open(path, "w")`` would give (``0o666`` minus the umask), not the
owner-only mode of :func:`tempfile.mkstemp`.

Examples
--------
>>> import pathlib, tempfile
>>> out = pathlib.Path(tempfile.mkdtemp()) / "hello.txt"
>>> with atomic_path(out) as tmp:
...     _ = tmp.write_text("hi")
>>> out.read_text()
'hi'
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path"]


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success it replaces ``path``.

    Parameters
    ----------
    path
        The final file.  Its folder is created if missing.
    suffix
        Suffix of the temporary file (some writers pick the format from it); defaults to the
        final file's suffix.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=path.suffix if suffix is None else suffix, dir=path.parent
    )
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
