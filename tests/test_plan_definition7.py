"""Plans against Definition 7: a step at which no agent switches region is no step of the
induced path, so no copy may move during it (found on level 2, docs/rl.md; not fixed yet)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from secmarl.plan import plan
from secmarl.rl.factory import scenario_and_wts


def _copy_moves_while_real_stays(p) -> list[int]:
    """Steps ``k`` of the lasso where every real agent stays and some copy moves."""
    real = list(p.prefix) + list(p.suffix) + [p.suffix[0]]
    copy = list(p.copy_prefix) + list(p.copy_suffix) + [p.copy_suffix[0]]
    return [
        k
        for k in range(len(real) - 1)
        if tuple(real[k]) == tuple(real[k + 1]) and tuple(copy[k]) != tuple(copy[k + 1])
    ]


@pytest.mark.xfail(
    strict=True,
    reason="known defect: the twin product lets the copy move at an all-stay real step, which "
    "Definition 7 removes from the flown path (level 2 from (r0c2, r0c2): Type-A fails in flight)",
)
def test_no_copy_moves_at_a_step_where_every_agent_stays():
    from secmarl.envs.tasks import spec

    sc, wts = scenario_and_wts(spec("SecureDrones-L2-v0").scenario)
    q = wts[0].states.index("r0c2")
    p = plan(sc, security="AB", wts=tuple(replace(w, initial=(q,)) for w in wts))
    assert _copy_moves_while_real_stays(p) == []
