"""The lasso closes on the whole twin state: a copy may force a longer period (Defs. 8-9).

One agent sits in a secret region forever (a self-loop of weight 1); the only copies with its
observation alternate between two non-secret regions.  Any single copy path has period 2, so the
cheapest product lasso goes round the real self-loop twice: ``J_suffix = 2``.  (Closing the lasso
on the *set* of copies instead would give period 1 and ``J_suffix = 1``.)  Both planners must
return the paper's value, computed here by hand.
"""

from __future__ import annotations

import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.ltl import translate
from secmarl.plan import plan


def _agent() -> WTS:
    # 0 = start (non-secret), 1 = secret target, 2/3 = the alternating copies
    return WTS(
        agent="a1",
        states=("start", "s", "n1", "n2"),
        initial=(0,),
        transitions=(
            Transition(0, 1, 3.0),
            Transition(0, 2, 3.0),
            Transition(1, 1, 1.0),
            Transition(2, 3, 1.0),
            Transition(3, 2, 1.0),
        ),
        labels=(frozenset(), frozenset({"goal"}), frozenset(), frozenset()),
        observations=("y0", "y1", "y1", "y1"),
        secret=(False, True, False, False),
    )


@pytest.mark.parametrize("algorithm", ["fast", "paper"])
def test_copy_period_doubles_the_suffix(algorithm):
    w = _agent()
    p = plan(
        None, security="A", algorithm=algorithm, wts=[w], automaton=translate("F G goal"), beta=0.5
    )
    assert p.suffix_cost == pytest.approx(2.0)  # two laps of the real self-loop
    assert p.prefix_cost == pytest.approx(3.0)
    assert p.cost == pytest.approx(0.5 * 3.0 + 0.5 * 2.0)
    assert [q[0] for q in p.suffix] == [1, 1]
    assert sorted(c[0] for c in p.copy_suffix) == [2, 3]
