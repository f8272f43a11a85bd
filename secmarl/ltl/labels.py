"""Atomic propositions of a multi-agent task and the letters a global state produces.

The task formula speaks about agents through suffixed propositions (paper Section 5 writes
``scan^1``): ``label_k`` holds when agent ``k`` (1-based, in the scenario's ``[[agents]]`` order)
is in a region labelled ``label``; a bare ``label`` holds when *some* agent is.  Region labels may
therefore not end in ``_<digits>`` (the scenario validator enforces it), which makes the split
unambiguous.

The *letter* of a global state ``(q^1, ..., q^M)`` is the set of propositions true in it; this is
``L_g`` of Definition 2 flattened into one alphabet.  Planner, verifier and environment all use
:func:`global_letter`, so a plan's trace is exactly the word the verifier checks.

Examples
--------
>>> sorted(global_letter([frozenset({"scan"}), frozenset()]))
['scan', 'scan_1']
>>> split_proposition("transmit_2"), split_proposition("obs")
(('transmit', 2), ('obs', None))
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

__all__ = [
    "global_letter",
    "split_proposition",
    "is_agent_suffixed",
    "agent_index_problem",
    "MAX_AGENT_DIGITS",
]

_SUFFIX = re.compile(r"^(?P<label>.+)_(?P<k>[0-9]+)$")

MAX_AGENT_DIGITS = 18
"""Most digits of an agent index ``label_k``: the parser refuses longer suffixes (a 5000-digit
index would not even convert to an ``int``), and :func:`split_proposition` saturates them."""


def agent_index_problem(name: str) -> str | None:
    """Why the agent suffix of proposition ``name`` is refused (too many digits), or ``None``."""
    m = _SUFFIX.match(name)
    if m is None or len(m.group("k")) <= MAX_AGENT_DIGITS:
        return None
    short = name if len(name) <= 40 else f"{name[:20]}...{name[-8:]}"
    return (
        f"agent index too large: proposition {short!r} ends in a {len(m.group('k'))}-digit "
        f"index (at most {MAX_AGENT_DIGITS} digits)"
    )


def is_agent_suffixed(name: str) -> bool:
    """Whether ``name`` ends in ``_<digits>`` (forbidden for region labels)."""
    return _SUFFIX.match(name) is not None


def split_proposition(ap: str) -> tuple[str, int | None]:
    """Split ``label_k`` into ``(label, k)``; a bare label gives ``(label, None)``.

    An index of more than :data:`MAX_AGENT_DIGITS` digits (which the parser refuses) is
    saturated to ``10 ** MAX_AGENT_DIGITS``, above any agent.
    """
    m = _SUFFIX.match(ap)
    if m is None:
        return ap, None
    k = m.group("k")
    return m.group("label"), (int(k) if len(k) <= MAX_AGENT_DIGITS else 10**MAX_AGENT_DIGITS)


def global_letter(
    labels: Sequence[Iterable[str]], restrict: frozenset[str] | None = None
) -> frozenset[str]:
    """Propositions true in a global state whose agents carry region labels ``labels``.

    Parameters
    ----------
    labels
        ``labels[i]`` is ``L_i(q^i)`` for agent ``i`` (0-based here, ``_{i+1}`` in propositions).
    restrict
        If given, only propositions in this set are returned (e.g. an automaton's APs).
    """
    out: set[str] = set()
    for i, agent_labels in enumerate(labels):
        for label in agent_labels:
            out.add(label)
            out.add(f"{label}_{i + 1}")
    if restrict is not None:
        out &= restrict
    return frozenset(out)
