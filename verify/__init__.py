"""Rollout verifier: LTL acceptance and Type-A/B security of logged runs (paper Defs. 5-7).

Any policy's run (the reference planner, an RL agent, a hand-written controller, a flight log)
is written in the ``secmarl.rollout/1`` format (``docs/formats.md``) and checked by
:func:`verify`, which returns a :class:`Verdict` with evidence: the global path of Definition 7,
the LTL verdict, a Type-A copy path (or the first agent and step at which none can exist) and
the first Type-B violation.  ``secmarl verify`` is the command-line front end.

Examples
--------
>>> import os, tempfile
>>> from secmarl.verify import verify, write_discrete_rollout
>>> p = os.path.join(tempfile.mkdtemp(), "bad.jsonl")
>>> write_discrete_rollout(p, scenario="example1", agents=["agent1", "agent2"],
...                        states=[["A", "B"], ["F", "A"]], loop=None)
>>> v = verify(p, security="AB")
>>> v.ok, v.type_a.verdict, v.type_b.step
(False, 'insecure', 0)
"""

from .api import SECURITY_KINDS, SEMANTICS, resolve_scenario, verify
from .discretize import DiscretePath, apply_semantics, discretize
from .finite import DEFAULT_LAPS, FiniteScores, finite_scores, laps_of
from .policy import PolicyScore, read_policy_document, score_rollout
from .rollout import FORMAT, Rollout, read_rollout
from .security import type_a, type_a_agent, type_b
from .verdict import VERDICT_FORMAT, LTLResult, TypeAResult, TypeBResult, Verdict
from .write import write_discrete_rollout, write_rollout

__all__ = [
    "verify",
    "Verdict",
    "LTLResult",
    "TypeAResult",
    "TypeBResult",
    "VERDICT_FORMAT",
    "Rollout",
    "FORMAT",
    "read_rollout",
    "write_rollout",
    "write_discrete_rollout",
    "DiscretePath",
    "discretize",
    "apply_semantics",
    "resolve_scenario",
    "type_a",
    "type_a_agent",
    "type_b",
    "SECURITY_KINDS",
    "SEMANTICS",
    "FiniteScores",
    "finite_scores",
    "laps_of",
    "DEFAULT_LAPS",
    "PolicyScore",
    "score_rollout",
    "read_policy_document",
]
