"""The drones' rewards: the reward modes, the potential of the dense one, each step's rewards.

The section "Rewards" of :mod:`secmarl.envs.secure_drones`.  :func:`step_rewards` pays, per step
and agent, the acceptance bonus plus the decrease of the automaton distance
(``reward="progress"``) or of a potential in the product of the agents' abstraction with the
task automaton (``"abstraction"``, :mod:`secmarl.envs.shaping`, built by
:func:`abstraction_potential`; ``"secure-abstraction"``: the same product restricted to the
Type-B secure global states, so the potential is ``d_max + 2`` outside them) or neither
(``"acceptance"``), less the obstacle and invalid-move penalties.  A callable ``reward`` gets
the environment and returns each agent's reward (the invalid-move penalty still applies).

Examples
--------
>>> check_reward("abstraction")
>>> check_reward("distance")
Traceback (most recent call last):
    ...
secmarl.errors.InputError: reward: unknown reward 'distance'; use one of ('progress', ...)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from secmarl.envs.task import TaskTracker
from secmarl.errors import InputError

__all__ = [
    "REWARDS",
    "check_reward",
    "check_penalty",
    "abstraction_potential",
    "env_potential",
    "step_rewards",
]

REWARDS = ("progress", "acceptance", "abstraction", "secure-abstraction")


def check_reward(reward: str | Callable[..., Mapping[str, float]]) -> None:
    """Check that ``reward`` is one of :data:`REWARDS` or a callable.

    Parameters
    ----------
    reward : str or callable
        The environment's ``reward`` argument; a callable gets the environment and returns
        each agent's reward.

    Raises
    ------
    InputError
        If it is neither, naming the reward modes.
    """
    if not (isinstance(reward, str) and reward in REWARDS) and not callable(reward):
        raise InputError(f"unknown reward {reward!r}; use one of {REWARDS}", field="reward")


def check_penalty(value: Any, field: str) -> float:
    """``value`` as a float, checked to be a finite number >= 0.

    Parameters
    ----------
    value : float
        A penalty argument of the environment (``invalid_move_penalty``).
    field : str
        Its name, for the error.

    Returns
    -------
    float

    Raises
    ------
    InputError
        If it is negative or not finite.
    """
    penalty = float(value)
    if not np.isfinite(penalty) or penalty < 0:
        raise InputError(f"must be a finite number >= 0, got {value!r}", field=field)
    return penalty


def abstraction_potential(
    scenario: Any,
    partition: Any,
    task: TaskTracker,
    centroids: np.ndarray,
    wts: Sequence[Any] | None,
    *,
    secure: bool = False,
    stacklevel: int = 3,
) -> tuple[Any, Sequence[Any] | None]:
    """The product potential of ``reward="abstraction"``, or ``None`` if the product is too large.

    Parameters
    ----------
    scenario : Scenario
        The geometric scenario (its WTSs are built from it if ``wts`` is ``None``).
    partition : Partition
        Its partition (the regions' vertices).
    task : TaskTracker
        The task automaton.
    centroids : numpy.ndarray
        The regions' centroids, shape ``(p, n)``.
    wts : sequence of WTS or None
        The agents' WTSs, or ``None`` to build them (one QP per candidate transition).
    secure : bool
        Restrict the product to the Type-B secure global states
        (:func:`secmarl.envs.shaping.type_b_states`; ``reward="secure-abstraction"``).
    stacklevel : int
        Of the warning, counted from this function (3: the caller of the environment).

    Returns
    -------
    potential : AbstractionPotential or None
        ``None`` (with a warning) if the product has more than
        ``secmarl.envs.shaping.MAX_PRODUCT_STATES`` states, checked before building the WTSs.
    wts : sequence of WTS or None
        ``wts``, or the WTSs built for the potential.
    """
    from secmarl.envs.shaping import MAX_PRODUCT_STATES, AbstractionPotential, type_b_states

    p, S, M = len(scenario.regions), task.n_states, len(scenario.agents)
    if p**M * S > MAX_PRODUCT_STATES:  # checked before building the WTSs (QPs)
        warnings.warn(
            f"reward='{'secure-' if secure else ''}abstraction': the product has "
            f"{p}^{M} x {S} = {p**M * S} states "
            f"(more than {MAX_PRODUCT_STATES}); falling back to reward='progress'",
            stacklevel=stacklevel,
        )
        return None, wts
    if wts is None:
        from secmarl.abstraction import build_wts

        wts = tuple(build_wts(scenario))
    potential = AbstractionPotential.build(
        wts,
        task.automaton,
        centroids=centroids,
        vertices=[np.asarray(r.vertices, dtype=float) for r in partition.regions],
        keep=type_b_states(wts) if secure else None,
    )
    return potential, wts


def env_potential(env: Any) -> float:
    """The potential of the environment's state for ``"abstraction"`` / ``"secure-abstraction"``.

    ``phi = d + c`` of :mod:`secmarl.envs.shaping` on the regions, the leading automaton runs
    and the positions.  With ``"secure-abstraction"`` less ``L * laps`` as well, ``L`` the
    product's ``unreachable`` value (``d_max + 2``) and ``laps`` the most accepting visits of
    one run: after a lap ``d`` jumps back up to the way to the next lap (at most ``d_max``), so
    without the term each lap after the first pays ``-d`` at its completion, earned back only
    over the next lap, and a discounted learner stops after one lap (measured on L1: 1 lap in
    every curve episode of three 5e5-step PPO-Lagrangian runs).  With it the completing step
    pays at least ``2 - c``; the shaping stays potential-based (``laps`` is part of the state).

    Parameters
    ----------
    env : raw_env
        The environment (its ``potential``, ``regions``, ``leaders``, ``x``, ``laps`` and
        ``reward_kind`` are read).

    Returns
    -------
    float
    """
    phi = env.potential.potential(env.regions, env.leaders, env.x)
    if env.reward_kind == "secure-abstraction":
        phi -= env.potential.unreachable * env.laps
    return float(phi)


def step_rewards(
    env: Any, accepted: bool, progress: float, entered_obstacle: np.ndarray
) -> tuple[dict[str, float], float]:
    """Each agent's reward for one step, and the product potential after it.

    Per agent: ``acceptance_bonus * accepted``, plus ``progress`` (``reward="progress"``) or
    ``phi_prev - phi_new`` (``"abstraction"``, ``"secure-abstraction"``), less
    ``obstacle_penalty`` if it entered an obstacle region; a callable ``reward`` gives these
    instead.  Either way less ``invalid_move_penalty`` for an invalid move.

    Parameters
    ----------
    env : raw_env
        The environment, after the step's move (its ``reward_kind``, penalties, bonus,
        ``potential`` and state are read, not changed).
    accepted : bool
        Whether one automaton run has just visited ``F`` once more than any run before.
    progress : float
        ``d_prev - d_new``, the decrease of the automaton distance.
    entered_obstacle : numpy.ndarray
        Per agent, whether it just entered a region labelled ``obs``, boolean.

    Returns
    -------
    rewards : dict of str to float
        Per agent id.
    phi : float
        The potential after the step (the previous one unless ``reward="abstraction"``).
    """
    phi = env._phi
    if callable(env.reward_kind):
        rewards = {a: float(r) for a, r in env.reward_kind(env).items()}
    else:
        shared = env.acceptance_bonus * accepted
        if env.reward_kind == "progress":
            shared += float(progress)
        elif env.potential is not None:
            phi = env_potential(env)
            shared += env._phi - phi
        pen = (shared - env.obstacle_penalty * entered_obstacle).tolist()
        rewards = dict(zip(env.possible_agents, pen, strict=True))
    if env.invalid_move_penalty and env.invalid_step.any():
        for i in np.flatnonzero(env.invalid_step).tolist():
            rewards[env.possible_agents[i]] -= env.invalid_move_penalty
    return rewards, phi
