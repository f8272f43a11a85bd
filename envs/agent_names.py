"""The environment's agent ids: the scenario's agent names in PettingZoo's convention.

PettingZoo expects agent ids of the form ``<descriptor>_<number>`` (``pettingzoo.test.api_test``
warns otherwise); a scenario's agent names are the user's choice.  :func:`agent_ids` gives the ids
of the drone environment (:mod:`secmarl.envs.secure_drones`, section "Agent names") for either
convention of its ``agent_names`` argument.

Examples
--------
>>> agent_ids(["drone1", "drone2"], "pettingzoo")
['drone_1', 'drone_2']
>>> agent_ids(["drone1", "drone2"], "scenario")
['drone1', 'drone2']
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from secmarl.errors import InputError

__all__ = ["AGENT_NAMES", "agent_ids", "pettingzoo_agent_names"]

AGENT_NAMES = ("pettingzoo", "scenario")

_PZ_NAME = re.compile(r"[a-z]+_[0-9]+")


def pettingzoo_agent_names(names: Sequence[str]) -> tuple[str, ...]:
    """Environment agent ids for the scenario's agent ``names``, in PettingZoo's convention.

    A name already of the form ``<descriptor>_<number>`` (``drone_1``) is kept; any other
    becomes ``<descriptor>_<k>`` with ``k`` its 1-based position (the ``k`` of the task's
    ``label_k`` propositions) and the descriptor its lower-case letters without the trailing
    digits (``drone1`` -> ``drone_1``, ``Scout-A`` -> ``scouta_1``; ``agent`` if none).  If that
    gives duplicates, every agent is ``agent_<k>``.

    >>> pettingzoo_agent_names(["drone1", "drone2"])
    ('drone_1', 'drone_2')
    >>> pettingzoo_agent_names(["drone_1", "relay"])
    ('drone_1', 'relay_2')
    """
    out = []
    for k, name in enumerate(names, start=1):
        if _PZ_NAME.fullmatch(name):
            out.append(name)
            continue
        descriptor = re.sub(r"[^a-z]", "", name.lower().rstrip("0123456789")) or "agent"
        out.append(f"{descriptor}_{k}")
    if len(set(out)) != len(out):
        out = [f"agent_{k}" for k in range(1, len(names) + 1)]
    return tuple(out)


def agent_ids(names: Sequence[str], agent_names: str) -> list[str]:
    """The environment's agent ids for the scenario's agent ``names``.

    Parameters
    ----------
    names : sequence of str
        The scenario's agent names, in the scenario's order.
    agent_names : {"pettingzoo", "scenario"}
        ``"pettingzoo"``: :func:`pettingzoo_agent_names`; ``"scenario"``: the names themselves.

    Returns
    -------
    list of str
        One id per agent, in the scenario's order (the environment's ``possible_agents``).

    Raises
    ------
    InputError
        If ``agent_names`` is neither ``"pettingzoo"`` nor ``"scenario"``.
    """
    if agent_names not in AGENT_NAMES:
        raise InputError(
            f"must be 'pettingzoo' or 'scenario', got {agent_names!r}", field="agent_names"
        )
    if agent_names == "pettingzoo":
        return list(pettingzoo_agent_names(names))
    return list(names)
