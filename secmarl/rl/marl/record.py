"""The record of a BenchMARL run (``out/run.json``, format :data:`RECORD_FORMAT`) read back.

:func:`secmarl.rl.marl.train.train_benchmarl` writes it; :mod:`secmarl.rl.marl.evaluate`
reads it to find the checkpoint and the environment the policy was trained in.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from secmarl.errors import InputError

__all__ = ["RECORD_FORMAT", "read_run"]

RECORD_FORMAT = "secmarl.rl-run/1"


def read_run(out: str | Path) -> dict[str, Any]:
    """The record ``out/run.json`` of :func:`train_benchmarl` (``out`` or the file itself).

    Raises
    ------
    InputError
        If the file is missing or is no record of :data:`RECORD_FORMAT`.
    """
    path = Path(out)
    path = path / "run.json" if path.is_dir() else path
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read the run record: {err}", file=str(path)) from err
    if not isinstance(record, dict) or record.get("format") != RECORD_FORMAT:
        raise InputError(f"not a {RECORD_FORMAT} record", file=str(path), field="format")
    return record
