"""Translator backends: the built-in LTL2BA-style translator and Spot.

A backend is anything satisfying :class:`Backend` (a ``typing.Protocol``).  :func:`translate`
dispatches on a backend name (``"builtin"``, the default, or ``"spot"``) or takes a backend
object.  Spot's Python bindings are used only when ``import spot`` gives the real Spot (the PyPI
package called ``spot`` is an unrelated tool); otherwise asking for ``"spot"`` raises
:class:`~secmarl.errors.BackendUnavailableError` saying how to install it.

Examples
--------
>>> aut = translate("a U b")
>>> aut.n_states, sorted(aut.aps)
(2, ['a', 'b'])
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from secmarl.errors import (
    ArgumentTypeError,
    BackendUnavailableError,
    InputError,
    TranslationBudgetError,
)
from secmarl.ltl.automaton import BuchiAutomaton
from secmarl.ltl.formula import Formula, nnf
from secmarl.ltl.parser import parse
from secmarl.ltl.translate import DEFAULT_MAX_STATES, ba_from_masks, translate_builtin
from secmarl.util.budget import state_limit

__all__ = [
    "Backend",
    "BuiltinBackend",
    "SpotBackend",
    "BACKENDS",
    "get_backend",
    "translate",
    "spot_available",
]

SPOT_HINT = (
    "Spot is not on PyPI (the PyPI package named 'spot' is an unrelated tool). Install Spot's "
    "Python bindings with conda (conda install -c conda-forge spot), from LRDE's Debian/Ubuntu "
    "repository (apt install python3-spot; see https://spot.lre.epita.fr/install.html), or build "
    "Spot from source with --enable-python; or use the built-in translator (backend 'builtin')."
)


@runtime_checkable
class Backend(Protocol):
    """An LTL -> NBA translator."""

    name: str

    def available(self) -> bool:
        """Whether the backend can be used in this environment."""
        ...

    def translate(self, formula: Formula) -> BuchiAutomaton:
        """A Büchi automaton accepting exactly the words satisfying ``formula``."""
        ...


class BuiltinBackend:
    """Gastin-Oddoux's LTL2BA construction with reductions (:mod:`secmarl.ltl.translate`)."""

    name = "builtin"

    def available(self) -> bool:
        return True

    def translate(self, formula: Formula, *, max_states: int | None = None) -> BuchiAutomaton:
        return translate_builtin(formula, max_states=max_states)


def _import_spot():
    try:
        import spot  # type: ignore[import-not-found]
    except ImportError as err:
        raise BackendUnavailableError(
            f"the 'spot' backend is not available ({err}). {SPOT_HINT}"
        ) from err
    if not (hasattr(spot, "translate") and hasattr(spot, "formula")):
        raise BackendUnavailableError(
            f"'import spot' found a module without spot.translate ({spot.__file__}), not Spot's "
            f"bindings. {SPOT_HINT}"
        )
    return spot


def spot_available() -> bool:
    """Whether Spot's Python bindings can be imported."""
    try:
        _import_spot()
    except BackendUnavailableError:
        return False
    return True


def _boolean_cubes(f: Formula, aps: tuple[str, ...]) -> list[tuple[int, int]]:
    from secmarl.ltl.vwaa import _Builder, to_core

    if not f.is_boolean:
        raise ValueError(f"edge label {f} is not Boolean")
    b = _Builder(aps)
    return [(p, n) for p, n, _ in b.delta(to_core(nnf(f)))]


class SpotBackend:
    """Spot's ``spot.translate(f, "BA")`` converted to :class:`BuchiAutomaton`."""

    name = "spot"

    def available(self) -> bool:
        return spot_available()

    def translate(self, formula: Formula) -> BuchiAutomaton:
        spot = _import_spot()
        aut = spot.translate(spot.formula(str(formula)), "BA")
        bdict = aut.get_dict()
        aps = tuple(sorted(formula.aps))
        n = aut.num_states()
        trans: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
        for e in aut.edges():
            label = parse(str(spot.bdd_to_formula(e.cond, bdict)))
            for p, q in _boolean_cubes(label, aps):
                trans[e.src].append((p, q, e.dst))
        accepting = {s for s in range(n) if aut.state_is_accepting(s)}
        initial = [aut.get_init_state_number()]
        return ba_from_masks(trans, initial, accepting, aps, frozenset(formula.aps))


BACKENDS: dict[str, Backend] = {"builtin": BuiltinBackend(), "spot": SpotBackend()}


def get_backend(backend: str | Backend) -> Backend:
    """Resolve a backend name (``"builtin"``, ``"spot"``) or pass a backend object through."""
    if isinstance(backend, str):
        try:
            return BACKENDS[backend]
        except KeyError:
            raise InputError(
                f"unknown LTL backend {backend!r}; choose one of {', '.join(BACKENDS)}",
                field="backend",
            ) from None
    if isinstance(backend, Backend):
        return backend
    raise ArgumentTypeError(
        f"backend must be a name or a Backend, got {type(backend).__name__}", field="backend"
    )


def translate(
    formula: Formula | str, backend: str | Backend = "builtin", *, max_states: int | None = None
) -> BuchiAutomaton:
    """Translate an LTL formula (or its text) to a nondeterministic Büchi automaton.

    Parameters
    ----------
    formula
        A :class:`~secmarl.ltl.formula.Formula` or text in Spot's syntax.
    backend
        ``"builtin"`` (default), ``"spot"``, or an object implementing :class:`Backend`.
    max_states
        State budget (default :data:`secmarl.ltl.translate.DEFAULT_MAX_STATES`).  The built-in
        translator stops as soon as its degeneralized automaton would exceed it; other backends'
        results are checked afterwards.

    Raises
    ------
    LTLSyntaxError
        If ``formula`` is text that does not parse.
    TranslationBudgetError
        If the automaton would exceed ``max_states`` (the message names the stage and size).
    BackendUnavailableError
        If ``backend="spot"`` and Spot's Python bindings are not installed.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    if not isinstance(f, Formula):
        raise ArgumentTypeError(
            f"translate() needs a Formula or str, got {type(formula).__name__}", field="formula"
        )
    impl = get_backend(backend)
    if isinstance(impl, BuiltinBackend):
        return impl.translate(f, max_states=max_states)
    aut = impl.translate(f)
    limit = state_limit(DEFAULT_MAX_STATES if max_states is None else max_states)
    if aut.n_states > limit:
        raise TranslationBudgetError(
            f"the {impl.name} backend's automaton has {aut.n_states} states, more than the "
            f"budget of {limit} (stage: {impl.name} translation)",
            stage=f"{impl.name} translation",
            size=aut.n_states,
            limit=limit,
        )
    return aut
