"""No-plan diagnosis when only a beyond-the-paper option (``crossing="any-order"``) fails.

Hand-made system: drone 2 can show drone 1's secret observation only by stepping into ``b``,
which it must leave at once (no self-loop), so Type-B needs both to switch at the same instant;
in some crossing order drone 1 is alone in the secret region.  Synchronous AB/B plans exist, so
the diagnosis must name the crossing option, not a security kind.
"""

from __future__ import annotations

import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.errors import NoPlanError
from secmarl.ltl import translate
from secmarl.plan import plan


def _wts():
    states = ("a", "s", "b")
    obs = ("y0", "y1", "y1")
    one = WTS(
        agent="one",
        states=states,
        initial=(0,),
        transitions=tuple(Transition(u, v, 1.0) for u, v in ((0, 0), (0, 1), (1, 0))),
        labels=(frozenset(), frozenset({"goal"}), frozenset()),
        observations=obs,
        secret=(False, True, False),
    )
    two = WTS(
        agent="two",
        states=states,
        initial=(0,),
        transitions=tuple(Transition(u, v, 1.0) for u, v in ((0, 0), (0, 2), (2, 0))),
        labels=(frozenset(), frozenset(), frozenset()),
        observations=obs,
        secret=(False, False, False),
    )
    return [one, two]


def test_synchronous_plan_exists_but_any_order_has_none_and_says_why():
    wts, aut = _wts(), translate("G F goal_1")
    sync = plan(None, security="B", wts=wts, automaton=aut, beta=0.5)
    assert any(g == (1, 2) for g in sync.suffix)  # both switch together
    with pytest.raises(NoPlanError) as err:
        plan(None, security="B", wts=wts, automaton=aut, beta=0.5, crossing="any-order")
    d = err.value.diagnosis
    assert d.failing == "crossing"
    assert "crossing='any-order'" in str(err.value) and "a plan exists with security B" in str(
        err.value
    )
