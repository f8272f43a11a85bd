"""Plan documents given to ``secmarl plan --evaluate`` / ``--compare-with``: read, checked, scored.

A document is read only when it is a regular file (a FIFO, a device or a folder is refused
before anything is read) of at most :data:`MAX_DOCUMENT_BYTES` bytes; its lasso's regions are
checked against the scenario's WTSs (:func:`read_lasso_document`).
"""

from __future__ import annotations

import json
import os
import stat

from secmarl.errors import PlanFormatError

__all__ = ["MAX_DOCUMENT_BYTES", "PLAN_FORMAT", "read_lasso_document"]

PLAN_FORMAT = "secmarl.plan/1"
MAX_DOCUMENT_BYTES = 16 * 2**20
"""The largest plan document read, in bytes (16 MiB)."""


def _states(doc: dict, key: str, wts, file: str, required: bool):
    value = doc.get(key)
    if value is None:
        if required:
            raise PlanFormatError("missing", file=file, field=key)
        return None
    if not isinstance(value, list) or (required and key == "suffix" and not value):
        raise PlanFormatError(
            "must be a non-empty list of global states"
            if key == "suffix"
            else "must be a list of global states",
            file=file,
            field=key,
        )
    out = []
    for j, q in enumerate(value):
        if not isinstance(q, list) or len(q) != len(wts):
            raise PlanFormatError(
                f"must list one region per agent ({len(wts)})", file=file, field=f"{key}[{j}]"
            )
        row = []
        for i, name in enumerate(q):
            if not isinstance(name, str) or name not in wts[i].states:
                raise PlanFormatError(
                    f"unknown region {name!r}", file=file, field=f"{key}[{j}][{i}]"
                )
            row.append(wts[i].index(name))
        out.append(tuple(row))
    return out


def _read_document(file: str, field: str | None = None) -> bytes:
    """The bytes of plan document ``file``: a regular file (a FIFO, device or folder is refused
    before anything is read) of at most :data:`MAX_DOCUMENT_BYTES` bytes."""
    try:
        fd = os.open(file, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # a FIFO: no wait
    except OSError as err:
        raise PlanFormatError(f"cannot read: {err.strerror}", file=file, field=field) from err
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise PlanFormatError(
                "not a regular file (a FIFO, device or folder); give a plan document",
                file=file,
                field=field,
            )
        data = fh.read(MAX_DOCUMENT_BYTES + 1)
    if len(data) > MAX_DOCUMENT_BYTES:
        raise PlanFormatError(
            f"larger than {MAX_DOCUMENT_BYTES} bytes, the limit for a plan document",
            file=file,
            field=field,
        )
    return data


def read_lasso_document(path: str | os.PathLike, wts) -> dict:
    """Read a plan document's lasso: ``{"prefix", "suffix", "copy_prefix", "copy_suffix"}``."""
    file = os.fspath(path)
    try:
        text = _read_document(file).decode("utf-8")
    except UnicodeDecodeError as err:
        raise PlanFormatError(
            f"not UTF-8 text (byte {err.start}: {err.reason})", file=file
        ) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise PlanFormatError(f"invalid JSON: {err.msg}", file=file, line=err.lineno) from err
    except RecursionError:
        raise PlanFormatError("invalid JSON: nested too deeply", file=file) from None
    except ValueError as err:  # an integer of more than 4300 digits
        raise PlanFormatError(f"invalid JSON: {str(err).split(';')[0]}", file=file) from None
    if not isinstance(doc, dict):
        raise PlanFormatError("must be a JSON object (a plan document)", file=file)
    fmt = doc.get("format", PLAN_FORMAT)
    if fmt != PLAN_FORMAT:
        raise PlanFormatError(
            f"unknown format {fmt!r}, expected {PLAN_FORMAT!r}", file=file, field="format"
        )
    out = {
        "prefix": _states(doc, "prefix", wts, file, True),
        "suffix": _states(doc, "suffix", wts, file, True),
        "copy_prefix": _states(doc, "copy_prefix", wts, file, False),
        "copy_suffix": _states(doc, "copy_suffix", wts, file, False),
    }
    if (out["copy_prefix"] is None) != (out["copy_suffix"] is None):
        raise PlanFormatError(
            "give both copy_prefix and copy_suffix or neither", file=file, field="copy_suffix"
        )
    return out


def _evaluate_document(scenario, path: str, wts, **kwargs):
    """Read the lasso document ``path`` (``secmarl.plan/1``) and evaluate it on ``scenario``."""
    from secmarl.plan import evaluate  # imported where it runs: --help stays light

    lasso = read_lasso_document(path, wts)
    return evaluate(
        scenario,
        lasso["prefix"],
        lasso["suffix"],
        copy_prefix=lasso["copy_prefix"],
        copy_suffix=lasso["copy_suffix"],
        wts=wts,
        **kwargs,
    )
