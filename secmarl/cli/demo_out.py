"""The output folder of ``secmarl demo``: which files it may replace, and how it replaces them.

The demo writes its files (:data:`DEMO_FILES`) into a temporary sibling folder, then moves each
into ``--out``.  It replaces only what it can prove it wrote: the manifest
:data:`MANIFEST` in ``--out`` records the SHA-256 of every file a finished demo put there, and
an existing file at one of the demo's names is replaced only when it is a regular file (not a
symlink, folder, device ...) whose bytes match that record.  Anything else at those names, and
any file the demo did not write, is refused before the work starts (``OutputError``, exit 2)
and checked again just before the files move, so that nothing a user put there, before or
during the run, is ever deleted or overwritten.

Examples
--------
>>> import pathlib, tempfile
>>> out = pathlib.Path(tempfile.mkdtemp()) / "demo-out"
>>> check_out_folder(out) == out.resolve()
True
>>> out.mkdir(); (out / "episode.gif").mkdir()
>>> check_out_folder(out)
Traceback (most recent call last):
...
secmarl.errors.OutputError: ...episode.gif: --out: is a folder ...
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from secmarl.errors import OutputError
from secmarl.util.atomic import atomic_path

__all__ = ["DEMO_FILES", "MANIFEST", "check_out_folder", "staged_output"]

#: The files ``secmarl demo`` writes into ``--out``.
DEMO_FILES = ("rollout.jsonl", "verdict.json", "trajectories.png", "timeline.png", "episode.gif")
#: The record of what the last demo wrote (file name -> SHA-256), written last.
MANIFEST = ".secmarl-demo.json"
_MANIFEST_FORMAT = "secmarl.demo-manifest/1"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _read_manifest(folder: Path, where: dict) -> dict[str, set[str]]:
    """The file name -> accepted SHA-256 digests recorded in ``folder``'s manifest."""
    path = folder / MANIFEST
    if not path.exists() and not path.is_symlink():
        return {}
    bad = OutputError(
        "is not a manifest written by secmarl demo; the demo will not touch this folder",
        file=str(path),
        field=where.get("field"),
    )
    if path.is_symlink() or not path.is_file():
        raise bad
    try:
        with open(path, "rb") as f:
            data = json.loads(f.read(1 << 20))
    except (OSError, ValueError):
        raise bad from None
    files = data.get("files") if isinstance(data, dict) else None
    if data.get("format") != _MANIFEST_FORMAT or not isinstance(files, dict):
        raise bad
    record: dict[str, set[str]] = {}
    for name, digests in files.items():
        if name in DEMO_FILES and isinstance(digests, list):
            record[name] = {d for d in digests if isinstance(d, str)}
    return record


def _write_manifest(folder: Path, record: dict[str, set[str]]) -> None:
    doc = {
        "format": _MANIFEST_FORMAT,
        "note": "written by `secmarl demo`: the files it may replace in this folder",
        "files": {name: sorted(record[name]) for name in DEMO_FILES if record.get(name)},
    }
    with atomic_path(folder / MANIFEST) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def _check_names(folder: Path, where: dict) -> dict[str, set[str]]:
    """Refuse anything at the demo's names that is not a file the demo wrote."""
    record = _read_manifest(folder, where)
    for name in DEMO_FILES:
        path = folder / name
        try:
            st = path.lstat()
        except FileNotFoundError:
            continue
        except OSError as err:
            raise OutputError(f"cannot be inspected ({err.strerror})", file=str(path)) from None
        here = {"file": str(path), "field": where["field"]}
        if stat.S_ISLNK(st.st_mode):
            raise OutputError(
                "is a symlink; the demo replaces only files it wrote itself: move it away or "
                "choose another --out",
                **here,
            )
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(
                "is a folder the demo did not write; nothing was touched: move it away or "
                "choose another --out",
                **here,
            )
        if not stat.S_ISREG(st.st_mode):
            raise OutputError("is not a regular file; nothing was touched", **here)
        if _sha256(path) not in record.get(name, set()):
            raise OutputError(
                f"was not written by secmarl demo (no matching record in {MANIFEST}); "
                "nothing was touched: move it away or choose another --out",
                **here,
            )
    return record


def check_out_folder(out: str | os.PathLike) -> Path:
    """Validate ``--out`` before any work; returns the folder the files will go to.

    ``--out`` may be missing (it is created), or an existing folder holding only the demo's
    own files (:data:`DEMO_FILES` written by an earlier demo, with their :data:`MANIFEST`); a
    symlink to a folder is followed.  Refused: an existing file, a folder with other files in
    it, anything at the demo's names that the demo did not write (a folder, a symlink, a file
    whose bytes are not recorded in the manifest), the working folder or one of its parents, a
    parent folder that is missing or not writable.

    Raises
    ------
    OutputError
    """
    given = os.fspath(out)
    where = {"file": given, "field": "--out"}
    try:
        path = Path(os.path.realpath(given))
        exists, is_dir = path.exists(), path.is_dir()
    except (OSError, ValueError) as err:
        raise OutputError(f"cannot be used as a folder ({err})", **where) from None
    if exists and not is_dir:
        raise OutputError("exists and is not a folder: give a folder name", **where)
    cwd = Path.cwd().resolve()
    if path == cwd or path in cwd.parents:
        raise OutputError(
            "is the working folder (or one of its parents): give a subfolder", **where
        )
    if is_dir:
        _check_names(path, where)
        own = set(DEMO_FILES) | {MANIFEST}
        foreign = sorted(e.name for e in path.iterdir() if e.name not in own)
        if foreign:
            shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
            raise OutputError(
                f"holds files the demo did not write ({shown}); choose a new or empty --out",
                **where,
            )
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError("is not writable", **where)
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"the folder {str(parent)!r} does not exist", **where)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"the folder {str(parent)!r} is not writable", **where)
    return path


def _commit(staging: Path, final: Path) -> list[str]:
    """Move the staged files into ``final``; returns the names moved.

    Every target is checked again first (a file that appeared during the run is refused, not
    replaced).  The manifest accepts both the old and the new bytes while the files move, so an
    interruption leaves every file recognisable; stale files of an earlier demo that this run
    did not write (``--no-gif``) are removed only when their bytes match the record.
    """
    where = {"file": str(final), "field": "--out"}
    final.mkdir(exist_ok=True)
    record = _check_names(final, where)
    staged = [n for n in DEMO_FILES if (staging / n).is_file()]
    new = {n: _sha256(staging / n) for n in staged}
    _write_manifest(
        final, {n: record.get(n, set()) | ({new[n]} if n in new else set()) for n in DEMO_FILES}
    )
    for name in staged:
        target = final / name
        if target.exists() or target.is_symlink():
            os.replace(staging / name, target)  # checked above: a file of an earlier demo
        else:
            try:
                os.link(staging / name, target)  # never replaces a file that appeared since
            except FileExistsError:
                raise OutputError(
                    "appeared while the demo ran; it was left as it is", file=str(target)
                ) from None
            except OSError:
                os.rename(staging / name, target)
    for name in DEMO_FILES:
        stale = final / name
        if name in new or stale.is_symlink() or not stale.is_file():
            continue
        if _sha256(stale) in record.get(name, set()):
            stale.unlink()
    _write_manifest(final, {n: {d} for n, d in new.items()})
    return staged


def _remove_staging(staging: Path) -> None:
    """Delete the temporary folder: only the names the demo writes into it, then the folder."""
    for entry in staging.iterdir() if staging.is_dir() else ():
        if (
            entry.is_file()
            and not entry.is_symlink()
            and (entry.name in DEMO_FILES or entry.name.startswith("."))
        ):
            with contextlib.suppress(OSError):
                entry.unlink()
    with contextlib.suppress(OSError):
        staging.rmdir()


@contextlib.contextmanager
def staged_output(final: Path) -> Iterator[Path]:
    """Yield a temporary folder for the demo's files; on success they move into ``final``.

    On any exception (an interrupt, a signal turned into ``SystemExit`` by the CLI) the
    temporary folder is removed and ``final`` is left exactly as it was.
    """
    umask = os.umask(0)
    os.umask(umask)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{final.name}.new-", dir=final.parent))
    except OSError as err:
        raise OutputError(
            f"cannot write beside it in {str(final.parent)!r} ({err.strerror})",
            file=str(final),
            field="--out",
        ) from None
    try:
        os.chmod(staging, 0o777 & ~umask)
        yield staging
        _commit(staging, final)
    finally:
        _remove_staging(staging)
