"""The stable-baselines3 algorithms: their names, small-budget defaults, loading a saved model.

:data:`ALGOS` are the algorithms ``secmarl rl train`` trains; :func:`default_hyperparameters`
shrinks SB3's defaults to a small step budget; :func:`load_model` loads a model zip, with the
algorithm from its ``train.json`` (:func:`secmarl.rl.records.read_train_record`).
stable-baselines3 is imported on first use only (:mod:`secmarl.rl._deps`).

Examples
--------
>>> ALGOS
('ppo', 'sac', 'td3')
>>> default_hyperparameters("ppo", 500)
{'n_steps': 500, 'batch_size': 64, 'n_epochs': 10}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from secmarl.errors import InputError
from secmarl.rl._deps import require_sb3
from secmarl.rl.records import read_train_record

__all__ = ["ALGOS", "default_hyperparameters", "load_model"]

ALGOS = ("ppo", "sac", "td3")


def default_hyperparameters(algo: str, steps: int) -> dict[str, Any]:
    """Small-budget defaults: SB3's, with rollout and buffer sizes shrunk to fit ``steps``."""
    if algo == "ppo":
        n_steps = 1024 if steps >= 4096 else max(64, min(1024, steps))
        return {"n_steps": n_steps, "batch_size": min(64, n_steps), "n_epochs": 10}
    learning_starts = min(1000, max(10, steps // 10))
    return {"buffer_size": max(1000, min(200_000, steps)), "learning_starts": learning_starts}


def load_model(path: str | Path, algo: str | None = None) -> Any:
    """Load an SB3 model zip (``algo`` from ``train.json`` when not given, else tried in turn).

    Raises
    ------
    InputError
        If the file is missing or no algorithm can load it.
    BackendUnavailableError
        If stable-baselines3 is not installed.
    """
    sb3 = require_sb3()
    path = Path(path)
    if not path.is_file():
        raise InputError("no such model file", file=str(path), field="policy")
    if algo is None:
        record = read_train_record(path) or {}
        algo = record.get("algo")
    order = [algo] if algo else list(ALGOS)
    errors = []
    for name in order:
        if name not in ALGOS:
            raise InputError(f"unknown algorithm {name!r}, expected one of {ALGOS}", field="algo")
        cls = getattr(sb3, name.upper())
        try:
            return cls.load(str(path), device="cpu")
        except Exception as err:  # SB3 raises many kinds for a wrong algorithm or a bad zip
            errors.append(f"{name}: {err}")
    raise InputError(
        "not a stable-baselines3 model (" + "; ".join(errors) + ")", file=str(path), field="policy"
    )
