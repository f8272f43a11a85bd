"""Lazy access to the optional MARL stack (BenchMARL, TorchRL, TensorDict; extra ``marl``).

Nothing in :mod:`secmarl.rl.marl` imports BenchMARL at module level except
:mod:`secmarl.rl.marl.task` (which subclasses BenchMARL's ``TaskClass``); every public function
goes through :func:`require_benchmarl`, which turns a missing package into a
:class:`secmarl.errors.BackendUnavailableError` naming the extra, and pins torch to one thread
(:func:`secmarl.rl._deps.require_torch`).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from secmarl.errors import BackendUnavailableError

__all__ = ["MARL_HINT", "require_benchmarl"]

MARL_HINT = (
    "install the MARL extra: pip install 'secmarl[marl]' (BenchMARL 1.5.2 with torchrl 0.11.1, "
    "tensordict 0.11.0 and torch 2.13.0 CPU; see docs/rl-benchmarl.md)"
)


def require_benchmarl() -> ModuleType:
    """Import and return ``benchmarl`` (and torch, one intra-op thread).

    Raises
    ------
    BackendUnavailableError
        If BenchMARL, TorchRL or torch is not installed.
    """
    try:
        from secmarl.rl._deps import require_torch

        require_torch()
        importlib.import_module("torchrl")
        return importlib.import_module("benchmarl")
    except (ImportError, BackendUnavailableError) as err:
        raise BackendUnavailableError(f"BenchMARL is not installed; {MARL_HINT}") from err
