"""Lazy re-exports for the packages' ``__init__`` (PEP 562): a name loads its module on use.

A package's ``__init__`` states its public names; importing them all eagerly would make
``import secmarl.abstraction.wts`` (a dataclass) pay for the QP solver, because Python runs a
package's ``__init__`` before any of its modules.  :func:`exports` gives the package a module
``__getattr__`` that imports the module holding a name the first time it is asked for, and a
``__dir__`` that lists the names; ``from secmarl.abstraction import build_wts`` works as before.

Examples
--------
>>> getattr_, dir_ = exports("secmarl.geometry", {"Polytope": "secmarl.geometry.polytope"})
>>> getattr_("Polytope").__name__, "Polytope" in dir_()
('Polytope', True)
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping

__all__ = ["exports"]


def exports(
    package: str, where: Mapping[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose name ``n`` lives in ``where[n]``."""

    def __getattr__(name: str) -> object:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__
