"""Backend protocol and the Spot adapter, exercised with a stand-in ``spot`` module.

The stand-in implements the few calls the adapter uses (``formula``, ``translate``,
``bdd_to_formula``, the automaton's ``edges`` / ``num_states`` / ``state_is_accepting`` /
``get_init_state_number`` / ``get_dict``), serving a hand-written Büchi automaton for ``G F a``
whose edge labels are arbitrary Boolean formulas; the converted automaton must accept exactly
the words the direct semantics accepts.
"""

from __future__ import annotations

import sys
import types

import pytest

from secmarl.errors import BackendUnavailableError
from secmarl.ltl import Backend, BuchiAutomaton, accepts_lasso, evaluate_lasso, parse, translate
from secmarl.ltl.backends import BuiltinBackend, SpotBackend, get_backend


class _Edge:
    def __init__(self, src: int, dst: int, cond: str) -> None:
        self.src, self.dst, self.cond = src, dst, cond


class _Aut:
    # G F a as a 2-state BA: 0 --!a--> 0, 0 --a--> 1, 1 --(a | b & !b)--> 1, 1 --!a--> 0
    def __init__(self) -> None:
        self._edges = [
            _Edge(0, 0, "!a"),
            _Edge(0, 1, "a"),
            _Edge(1, 1, "a | (b & !b)"),
            _Edge(1, 0, "!(a | false)"),
        ]

    def get_dict(self):
        return None

    def num_states(self) -> int:
        return 2

    def edges(self):
        return iter(self._edges)

    def state_is_accepting(self, s: int) -> bool:
        return s == 1

    def get_init_state_number(self) -> int:
        return 0


@pytest.fixture
def fake_spot(monkeypatch):
    mod = types.ModuleType("spot")
    calls = []

    def translate_(f, *opts):
        calls.append((str(f), opts))
        return _Aut()

    mod.formula = lambda text: text
    mod.translate = translate_
    mod.bdd_to_formula = lambda cond, bdict: cond
    monkeypatch.setitem(sys.modules, "spot", mod)
    return calls


def test_spot_adapter_converts_automaton(fake_spot) -> None:
    f = parse("G F a & G (b | !b)")
    aut = translate(f, backend="spot")
    assert fake_spot == [(str(f), ("BA",))]
    assert isinstance(aut, BuchiAutomaton) and aut.aps == {"a", "b"}
    assert aut.n_states == 2 and aut.initial == (0,) and aut.accepting == {1}
    a, e = frozenset({"a"}), frozenset()
    for prefix, cycle in [([], [a]), ([a], [e]), ([e], [e, a]), ([], [frozenset({"b"})])]:
        assert accepts_lasso(aut, prefix, cycle) == evaluate_lasso(f, prefix, cycle)


def test_unrelated_spot_module_is_reported(monkeypatch) -> None:
    mod = types.ModuleType("spot")
    mod.__file__ = "/somewhere/spot/__init__.py"
    monkeypatch.setitem(sys.modules, "spot", mod)
    with pytest.raises(BackendUnavailableError, match="not Spot's"):
        translate("F a", backend="spot")
    assert not SpotBackend().available()


def test_backend_objects_and_protocol() -> None:
    assert isinstance(BuiltinBackend(), Backend) and isinstance(SpotBackend(), Backend)
    assert get_backend("builtin").name == "builtin"

    class Constant:
        name = "constant"

        def available(self) -> bool:
            return True

        def translate(self, formula):
            return translate(formula)

    assert translate("F a", backend=Constant()) == translate("F a")
    with pytest.raises(TypeError):
        translate("F a", backend=42)
