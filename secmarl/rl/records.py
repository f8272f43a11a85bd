"""What a training run leaves in its output folder, and how it is read back.

Every learner (:func:`secmarl.rl.train.train`, :func:`secmarl.rl.shared.train_shared`,
:func:`secmarl.rl.options_train.train_options`, ...) writes a ``train.json`` beside its model in
the format :data:`TRAIN_FORMAT`, and a ``learning_curve.csv`` with the columns
:data:`CURVE_FIELDS`, scored on the episodes of seeds ``CURVE_SEED_OFFSET + seed + k``.
:func:`read_train_record` finds the ``train.json`` of a model file, so evaluation rebuilds the
environment the model was trained in.

Nothing here imports the learners: they, the policies and the evaluation all depend on this
module.

Examples
--------
>>> CURVE_FIELDS[:3]
('steps', 'ltl_rate', 'ltl3_satisfied_rate')
>>> read_train_record("no/such/folder/model.zip") is None
True
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from secmarl.errors import InputError

__all__ = [
    "TRAIN_FORMAT",
    "CURVE_FIELDS",
    "CURVE_SEED_OFFSET",
    "TrainResult",
    "output_folder",
    "read_train_record",
]

#: The ``format`` of every ``train.json``.
TRAIN_FORMAT = "secmarl.rl-train/1"
#: The columns of ``learning_curve.csv``, ``steps`` first.
CURVE_FIELDS = (
    "steps",
    "ltl_rate",
    "ltl3_satisfied_rate",
    "ltl3_violated_rate",
    "type_a_rate",
    "type_b_rate",
    "detection_rate",
    "valid_rate",
    "return",
    "accepting_visits",
    "invalid_moves",
    "task_rate",
    "secure_task_rate",
    "laps",
)
#: Learning-curve episodes use seeds ``CURVE_SEED_OFFSET + seed + k`` (disjoint from the
#: default evaluation seeds).
CURVE_SEED_OFFSET = 10_000


@dataclass(frozen=True)
class TrainResult:
    """Where :func:`secmarl.rl.train.train` put things, and how long it took."""

    out: Path
    model_path: Path
    record: dict[str, Any]
    seconds: float


def output_folder(out: str | Path) -> Path:
    """``out`` as a folder that exists (created with its parents), or an :class:`InputError`."""
    out_dir = Path(out)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot create output folder: {err.strerror}", file=str(out)) from err
    return out_dir


def read_train_record(model_path: str | Path) -> dict[str, Any] | None:
    """The ``train.json`` written beside a model by ``secmarl rl train``, if there is one."""
    path = Path(model_path)
    for candidate in (path.parent / "train.json", path.parent.parent / "train.json"):
        if candidate.is_file():
            try:
                return json.loads(candidate.read_text())
            except json.JSONDecodeError as err:
                raise InputError(
                    f"invalid JSON: {err.msg}", file=str(candidate), line=err.lineno
                ) from err
    return None
