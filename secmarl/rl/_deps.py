"""Lazy access to the optional RL stack (stable-baselines3 and torch, extra ``rl``).

``secmarl`` itself never imports stable-baselines3 or torch; the functions here do, on first use,
and turn a missing package into a :class:`secmarl.errors.BackendUnavailableError` that says which
extra to install.  They also pin torch to one thread: the comparison budgets are sized for small
shared machines, where torch's default of one thread per core only adds contention.
sb3-contrib's ``MaskablePPO`` (the option-level learner, :mod:`secmarl.rl.options_train`) is
imported the same way.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from secmarl.errors import BackendUnavailableError

__all__ = ["INSTALL_HINT", "require_sb3", "require_torch", "require_maskable_ppo"]

INSTALL_HINT = (
    "install the RL extra: pip install 'secmarl[rl]' "
    "(torch is pinned to its CPU build, see the README)"
)

_THREADS_SET = False


def require_torch(threads: int = 1) -> ModuleType:
    """Import torch, limited to ``threads`` intra-op threads.

    Raises
    ------
    BackendUnavailableError
        If torch is not installed.
    """
    global _THREADS_SET
    try:
        torch = importlib.import_module("torch")
    except ImportError as err:
        raise BackendUnavailableError(f"torch is not installed; {INSTALL_HINT}") from err
    if not _THREADS_SET:
        torch.set_num_threads(threads)
        _THREADS_SET = True
    return torch


def require_sb3() -> ModuleType:
    """Import and return ``stable_baselines3`` (and torch, one thread).

    Raises
    ------
    BackendUnavailableError
        If stable-baselines3 or torch is not installed.
    """
    require_torch()
    try:
        return importlib.import_module("stable_baselines3")
    except ImportError as err:
        raise BackendUnavailableError(
            f"stable-baselines3 is not installed; {INSTALL_HINT}"
        ) from err


def require_maskable_ppo() -> Any:
    """sb3-contrib's ``MaskablePPO``, or a :class:`BackendUnavailableError` saying what to do."""
    require_sb3()
    try:
        from sb3_contrib import MaskablePPO
    except ImportError as err:
        raise BackendUnavailableError(
            "the option-level learner needs sb3-contrib (MaskablePPO): "
            "pip install sb3-contrib==2.9.2 (the version matching stable-baselines3 2.9.2)"
        ) from err
    return MaskablePPO
