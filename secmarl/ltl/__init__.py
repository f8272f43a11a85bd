"""LTL for secmarl (paper Sec. 2.5): parser, LTL -> Büchi translation, lasso semantics, LTL3.

See ``docs/ltl.md``.  Public API (the contract of ``docs/architecture.md``)::

    parse(text) -> Formula
    translate(formula_or_text, backend="builtin") -> BuchiAutomaton
    accepts_lasso(aut, prefix, cycle) -> bool          # automaton acceptance of u v^omega
    evaluate_lasso(formula, prefix, cycle) -> bool     # direct semantics
    ltl3(formula, prefix) -> "satisfied" | "violated" | "inconclusive"

Letters are frozensets of the propositions that are true.
"""

from secmarl.ltl.automaton import BuchiAutomaton, Cube, Edge, Guard, Letter
from secmarl.ltl.backends import (
    Backend,
    BuiltinBackend,
    SpotBackend,
    get_backend,
    spot_available,
    translate,
)
from secmarl.ltl.formula import Formula, nnf, simplify
from secmarl.ltl.lasso import accepts_lasso, evaluate_lasso
from secmarl.ltl.ltl3 import Monitor, ltl3
from secmarl.ltl.parser import parse
from secmarl.ltl.words import format_word, parse_word

__all__ = [
    "Formula",
    "parse",
    "nnf",
    "simplify",
    "translate",
    "Backend",
    "BuiltinBackend",
    "SpotBackend",
    "get_backend",
    "spot_available",
    "BuchiAutomaton",
    "Edge",
    "Guard",
    "Cube",
    "Letter",
    "accepts_lasso",
    "evaluate_lasso",
    "ltl3",
    "Monitor",
    "parse_word",
    "format_word",
]
