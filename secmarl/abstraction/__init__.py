"""The abstraction (paper Sec. 4.2, Definitions 1-2): from dynamics to transition systems.

* :mod:`secmarl.abstraction.feasibility` -- the sampled-data CBF QP of a transition (piqp;
  Problem 2, Lemma 3, Remarks 3-4) and the centralized QP of Algorithm 1;
* :mod:`secmarl.abstraction.wts` -- the frozen :class:`WTS` (Definition 1), its
  :class:`Transition` and :class:`Segment` (the QP's motion), :class:`Rejected` candidates;
* :mod:`secmarl.abstraction.build` -- :func:`build_wts`: one WTS per agent of a scenario;
* :mod:`secmarl.abstraction.gwts` -- the global WTS ``T_g`` (Definition 2).

Examples
--------
>>> from secmarl.abstraction import build_wts
>>> [(w.agent, w.n_states) for w in build_wts("example1")]
[('agent1', 6), ('agent2', 6)]
"""

from typing import TYPE_CHECKING

from secmarl.util.lazy import exports

__all__ = [
    "build_wts",
    "DEFAULT_WEIGHT",
    "WTS",
    "Transition",
    "Segment",
    "Rejected",
    "GlobalState",
    "GlobalWTS",
    "global_wts",
]

__getattr__, __dir__ = exports(
    __name__,
    {
        "DEFAULT_WEIGHT": "secmarl.abstraction.build",
        "build_wts": "secmarl.abstraction.build",
        "GlobalState": "secmarl.abstraction.gwts",
        "GlobalWTS": "secmarl.abstraction.gwts",
        "global_wts": "secmarl.abstraction.gwts",
        "WTS": "secmarl.abstraction.wts",
        "Rejected": "secmarl.abstraction.wts",
        "Segment": "secmarl.abstraction.wts",
        "Transition": "secmarl.abstraction.wts",
    },
)

if TYPE_CHECKING:  # the names as static tools see them; loaded on first use at run time
    from secmarl.abstraction.build import DEFAULT_WEIGHT, build_wts
    from secmarl.abstraction.gwts import GlobalState, GlobalWTS, global_wts
    from secmarl.abstraction.wts import WTS, Rejected, Segment, Transition
