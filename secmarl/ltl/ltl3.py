"""Three-valued LTL verdicts on finite prefixes (LTL3; Bauer, Leucker and Schallhart 2011).

A finite prefix ``u`` is ``"satisfied"`` if every infinite extension ``u w`` satisfies the
formula, ``"violated"`` if none does, ``"inconclusive"`` otherwise.  With NBAs ``A`` of
``phi`` and ``B`` of ``!phi``: ``u`` has a satisfying extension iff some state of ``A`` reached
on ``u`` has a non-empty language, and a violating one iff the same holds in ``B``.

Examples
--------
>>> a, e = frozenset({"a"}), frozenset()
>>> ltl3("F a", [e, a]), ltl3("G a", [a, e]), ltl3("G F a", [a])
('satisfied', 'violated', 'inconclusive')
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from secmarl.ltl.automaton import BuchiAutomaton
from secmarl.ltl.formula import Formula, lnot

__all__ = ["ltl3", "Monitor", "SATISFIED", "VIOLATED", "INCONCLUSIVE"]

SATISFIED = "satisfied"
VIOLATED = "violated"
INCONCLUSIVE = "inconclusive"


def _automata(formula: Formula | str, backend: str) -> tuple[BuchiAutomaton, BuchiAutomaton]:
    from secmarl.ltl.backends import translate
    from secmarl.ltl.parser import parse

    f = parse(formula) if isinstance(formula, str) else formula
    return translate(f, backend=backend), translate(lnot(f), backend=backend)


class Monitor:
    """Incremental LTL3 monitor: feed letters with :meth:`step`, read :attr:`verdict`.

    Examples
    --------
    >>> m = Monitor("a U b")
    >>> m.step({"a"}), m.step({"b"})
    ('inconclusive', 'satisfied')
    """

    def __init__(self, formula: Formula | str, *, backend: str = "builtin") -> None:
        self.pos, self.neg = _automata(formula, backend)
        self._live_pos = self.pos.nonempty_states()
        self._live_neg = self.neg.nonempty_states()
        self.reset()

    def reset(self) -> None:
        """Back to the empty prefix."""
        self._sp = frozenset(self.pos.initial) & self._live_pos
        self._sn = frozenset(self.neg.initial) & self._live_neg

    @property
    def verdict(self) -> str:
        """The LTL3 verdict of the letters read so far."""
        if not self._sp:
            return VIOLATED
        if not self._sn:
            return SATISFIED
        return INCONCLUSIVE

    def step(self, letter: Iterable[str]) -> str:
        """Read one letter (the set of true propositions); returns the new verdict."""
        letter = frozenset(letter)
        self._sp = self.pos.step(self._sp, letter) & self._live_pos
        self._sn = self.neg.step(self._sn, letter) & self._live_neg
        return self.verdict


def ltl3(
    formula: Formula | str, prefix: Sequence[Iterable[str]], *, backend: str = "builtin"
) -> str:
    """LTL3 verdict of the finite ``prefix``: ``"satisfied" | "violated" | "inconclusive"``."""
    m = Monitor(formula, backend=backend)
    for letter in prefix:
        m.step(letter)
    return m.verdict
