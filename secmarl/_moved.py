"""Where the flat modules of secmarl 0.1 went: their import paths keep working.

Until issue 23, ``secmarl/`` was a flat row of modules (``secmarl.wts``, ``secmarl.twin``,
``secmarl.plot_paths``, ...).  They now live in the sub-packages named after the pipeline's
stages (``docs/architecture.md``).  So that code written against the old paths keeps running,
:func:`install` puts a finder on :data:`sys.meta_path` that answers each old path of
:data:`MOVED` with a small facade module: every attribute is looked up, in order, in the
modules that now hold it, and the facade's ``__all__`` is the union of theirs.  The facade
holds no state of its own (``secmarl.wts.WTS is secmarl.abstraction.wts.WTS``).

New code imports from the packages; nothing inside secmarl imports an old path (a test checks).

Examples
--------
>>> import secmarl.wts, secmarl.abstraction.wts
>>> secmarl.wts.WTS is secmarl.abstraction.wts.WTS
True
>>> from secmarl.product import global_wts, is_type_b  # split over two packages
>>> global_wts.__module__, is_type_b.__module__
('secmarl.abstraction.gwts', 'secmarl.security.type_b')
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import types
from importlib.machinery import ModuleSpec

__all__ = ["MOVED", "install"]

#: Old module path -> the modules that now hold its names (looked up in this order).
MOVED: dict[str, tuple[str, ...]] = {
    "secmarl.labels": ("secmarl.ltl.labels",),
    "secmarl.partition": ("secmarl.geometry.partition", "secmarl.geometry.polytope"),
    "secmarl.generate": ("secmarl.scenario.generate",),
    "secmarl.feasibility": ("secmarl.abstraction.feasibility",),
    "secmarl.wts": ("secmarl.abstraction.wts",),
    "secmarl.product": (
        "secmarl.abstraction.gwts",
        "secmarl.security.type_b",
        "secmarl.plan.product",
    ),
    "secmarl.twin": ("secmarl.security.twin",),
    "secmarl.diagnose": ("secmarl.plan.diagnosis",),
    "secmarl.conjuncts": ("secmarl.plan.task_automaton",),
    "secmarl.plotting": ("secmarl.plots.partition",),
    "secmarl.plot_paths": ("secmarl.plots.paths",),
    "secmarl.plot_timeline": ("secmarl.plots.timeline",),
    "secmarl.plot_rollout": ("secmarl.plots.rollout",),
    "secmarl.style": ("secmarl.plots.style",),
}


class _Facade(types.ModuleType):
    """An old module path: attributes come from the modules that now hold them."""

    def __init__(self, name: str, targets: tuple[str, ...]) -> None:
        super().__init__(name, f"moved to {', '.join(targets)} (secmarl._moved)")
        self.__targets = targets

    def _modules(self) -> list[types.ModuleType]:
        return [importlib.import_module(t) for t in self.__targets]

    def __getattr__(self, attr: str):
        if attr.startswith("__"):
            raise AttributeError(attr)
        for module in self._modules():
            if hasattr(module, attr):
                return getattr(module, attr)
        raise AttributeError(
            f"module {self.__name__!r} (now {', '.join(self.__targets)}) has no attribute {attr!r}"
        )

    def __dir__(self) -> list[str]:
        names = set(super().__dir__())
        for module in self._modules():
            names.update(dir(module))
        return sorted(names)


class _Loader(importlib.abc.Loader):
    def create_module(self, spec: ModuleSpec) -> types.ModuleType:
        return _Facade(spec.name, MOVED[spec.name])

    def exec_module(self, module: types.ModuleType) -> None:
        names: list[str] = []
        for m in module._modules():  # type: ignore[attr-defined]
            names += [n for n in getattr(m, "__all__", ()) if n not in names]
        module.__all__ = names


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path=None, target=None) -> ModuleSpec | None:
        if fullname in MOVED:
            return importlib.util.spec_from_loader(fullname, _LOADER)
        return None


_LOADER = _Loader()


def install() -> None:
    """Answer the old module paths (idempotent; called by ``import secmarl``)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
