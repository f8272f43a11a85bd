"""What a step reports beside observations and rewards: per-agent infos, why an episode ended.

The section "Episode end" of :mod:`secmarl.envs.secure_drones`: an episode terminates, for all
agents together, when a drone leaves the workspace, touches a solid obstacle or (with
``terminate_on_invalid_move``) makes an invalid move, and is truncated at ``max_cycles``.
:func:`termination_reasons` finds the reasons of a step in that order, :func:`agent_infos` builds
``infos[agent]`` and :func:`end_of_episode` adds the keys of the last step.

Examples
--------
>>> import numpy as np
>>> reasons = termination_reasons(np.array([False, True]), np.array([False, False]), ())
>>> reasons
[('left_workspace', [1])]
>>> infos = {"drone_1": {}, "drone_2": {}}
>>> end_of_episode(infos, ["drone_1", "drone_2"], reasons)
>>> infos["drone_2"]["termination_agents"], infos["drone_1"]["terminated_by_self"]
(['drone_2'], False)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["TERMINATION_REASONS", "termination_reasons", "agent_infos", "end_of_episode"]

TERMINATION_REASONS = ("left_workspace", "obstacle", "invalid_move")


def termination_reasons(
    outside: np.ndarray, hit_obstacle: np.ndarray, invalid_move: np.ndarray | Sequence[bool]
) -> list[tuple[str, list[int]]]:
    """Why the episode ends at this step, first reason first.

    Parameters
    ----------
    outside : numpy.ndarray
        Per agent, whether it left the workspace, boolean.
    hit_obstacle : numpy.ndarray
        Per agent, whether it touched a solid obstacle, boolean.
    invalid_move : numpy.ndarray or ()
        Per agent, whether its move is invalid (``()`` when invalid moves do not terminate).

    Returns
    -------
    list of (str, list of int)
        The reasons of :data:`TERMINATION_REASONS` that apply, in that order, each with the
        indices of the agents that caused it; empty if the episode goes on.
    """
    return [
        (name, np.flatnonzero(flags).tolist())
        for name, flags in zip(
            TERMINATION_REASONS, (outside, hit_obstacle, invalid_move), strict=True
        )
        if np.any(flags)
    ]


def agent_infos(env: Any, contacts_step: np.ndarray, *, with_u: bool) -> dict[str, dict[str, Any]]:
    """``infos[agent]`` of a reset or step, the keys of the module docstring's table.

    Parameters
    ----------
    env : raw_env
        The environment, after the reset or step.
    contacts_step : numpy.ndarray
        Per agent, its contacts in this step.
    with_u : bool
        Whether to report the applied input ``u`` (steps, not resets).

    Returns
    -------
    dict of str to dict
        Per agent id; ``termination_*`` keys are added by :func:`end_of_episode`.
    """
    nba = sorted(env.nba)
    acc = bool(env.nba & env.task.accepting)
    dist = env.task.best_distance(env.nba)
    xs = env.x.tolist()
    us = env.last_u.tolist()
    regions = env.regions.tolist()
    contacts = env.contacts.tolist()
    step_contacts = contacts_step.tolist()
    invalid_step = env.invalid_step.tolist()
    invalid_moves = env.invalid_moves.tolist()
    out = {}
    for i, agent in enumerate(env.possible_agents):
        r = regions[i]
        info = {
            "region": env.region_names[r] if r >= 0 else None,
            "region_index": r,
            "labels": sorted(env.region_labels[r]) if r >= 0 else [],
            "nba_state": nba,
            "nba_accepting": acc,
            "nba_distance": dist,
            "contacts": contacts[i],
            "contacts_step": step_contacts[i],
            "x": xs[i],
            "t": float(env.t),
            "path_step": int(env.path_step),
            "nba_laps": int(env.laps),
            "invalid_move": invalid_step[i],
            "invalid_moves": invalid_moves[i],
        }
        if env.potential is not None:
            info["potential"] = float(env._phi)
        if with_u:
            info["u"] = us[i]
        out[agent] = info
    return out


def end_of_episode(
    infos: dict[str, dict[str, Any]],
    agents: Sequence[str],
    reasons: Sequence[tuple[str, Sequence[int]]],
) -> None:
    """Add the last step's keys to ``infos`` (in place).

    Parameters
    ----------
    infos : dict of str to dict
        :func:`agent_infos` of the last step.
    agents : sequence of str
        All agent ids (``possible_agents``), indexed by the reasons' agent indices.
    reasons : sequence of (str, sequence of int)
        :func:`termination_reasons`; empty for a truncation (``max_cycles``).
    """
    reason = reasons[0][0] if reasons else "max_cycles"
    culprits = [agents[i] for i in reasons[0][1]] if reasons else []
    for agent, info in infos.items():
        info["termination_reason"] = reason
        info["termination_agents"] = culprits
        info["terminated_by_self"] = agent in culprits
