"""The drones' actions: their spaces and the inputs they hold over one control period.

The section "Actions" of :mod:`secmarl.envs.secure_drones`: an action is the input ``u_i`` of
agent ``i``, or with ``normalize_actions=True`` a point of ``[-1, 1]^m`` mapped affinely onto the
input box ``[u_min, u_max]``; out-of-box actions are clipped.  :func:`read_actions` checks the
actions of one step (one per live agent, ``m`` finite numbers each, as PettingZoo's parallel API
expects) and :meth:`InputBox.inputs` maps them to inputs.

Examples
--------
>>> import numpy as np
>>> u_min, u_max = np.array([[-1.0, -2.0]]), np.array([[1.0, 2.0]])
>>> u = read_actions({"drone_1": [3.0, -1.0]}, ["drone_1"], ["drone_1"], 2)
>>> InputBox(u_min, u_max).inputs(u).tolist()
[[1.0, -1.0]]
>>> InputBox(u_min, u_max, normalize=True).inputs(u).tolist()
[[1.0, -2.0]]
>>> try:
...     read_actions({"d1": [0.0, 0.0]}, ["drone_1"], ["drone_1"], 2)
... except InputError as err:
...     print(err.message.split(":")[0])
no action for ['drone_1']; unknown agent key(s) 'd1' (did you mean 'drone_1'?)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from secmarl.envs.checks import real_vector
from secmarl.errors import InputError

__all__ = ["InputBox", "read_actions"]


@dataclass(frozen=True, eq=False)
class InputBox:
    """The agents' input boxes, their action spaces and the map from actions to inputs.

    Parameters
    ----------
    u_min, u_max : numpy.ndarray
        The input boxes, shape ``(M, m)``.
    normalize : bool
        Whether actions are in ``[-1, 1]^m`` (mapped affinely onto the box) instead of inputs.

    Attributes
    ----------
    mid, half : numpy.ndarray
        The boxes' centres and half widths, shape ``(M, m)``.
    """

    u_min: np.ndarray
    u_max: np.ndarray
    normalize: bool = False
    mid: np.ndarray = field(init=False, repr=False)
    half: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mid", 0.5 * (self.u_max + self.u_min))
        object.__setattr__(self, "half", 0.5 * (self.u_max - self.u_min))

    def spaces(self, agents: Sequence[str]) -> dict[str, gymnasium.spaces.Box]:
        """One float32 action space per agent id (``agents`` in the order of the boxes' rows)."""
        if self.normalize:
            m = self.u_min.shape[1]
            return {
                a: gymnasium.spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32) for a in agents
            }
        return {
            a: gymnasium.spaces.Box(
                self.u_min[i].astype(np.float32), self.u_max[i].astype(np.float32), dtype=np.float32
            )
            for i, a in enumerate(agents)
        }

    def inputs(self, u: np.ndarray) -> np.ndarray:
        """The inputs held over the period for the actions ``u``, shape ``(M, m)``.

        The actions clipped to the box, or with ``normalize`` clipped to ``[-1, 1]`` and mapped
        affinely onto it.
        """
        if self.normalize:
            u = np.minimum(np.maximum(u, -1.0), 1.0)
            return self.mid + self.half * u
        return np.minimum(np.maximum(u, self.u_min), self.u_max)


def read_actions(
    actions: Mapping[str, Any], live: Sequence[str], agents: Sequence[str], m: int
) -> np.ndarray:
    """The actions of one step as an array, checked.

    Parameters
    ----------
    actions : mapping of str to array_like
        One action per agent id.
    live : sequence of str
        The agents still in the episode; each needs an action.
    agents : sequence of str
        All agent ids (``possible_agents``), the rows of the result.
    m : int
        The input dimension.

    Returns
    -------
    numpy.ndarray
        Shape ``(M, m)``, float.

    Raises
    ------
    InputError
        If ``actions`` is not a mapping, a live agent has no action, a key is no agent id
        (the message names the missing agents and the unknown keys given, with the closest
        agent id for each: ``'d1'`` for ``'drone_1'``), or an action is not ``m``
        finite real numbers (strings, complex numbers, booleans and integers beyond the float
        range are refused, not cast; :func:`secmarl.envs.checks.real_vector`).
    """
    if not isinstance(actions, Mapping):
        raise InputError(
            f"must be a dict of one action per live agent ({list(live)}), "
            f"got {type(actions).__name__}",
            field="actions",
        )
    missing = [a for a in live if a not in actions]
    unknown = [k for k in actions if k not in agents]
    if missing or unknown:
        raise InputError(_key_problem(missing, unknown, live, agents), field="actions")
    u = np.zeros((len(agents), m))
    for i, agent in enumerate(agents):
        if agent in actions:
            u[i] = real_vector(actions[agent], m, field="actions", what=f"action of {agent}")
    return u


def _key_problem(
    missing: Sequence[str], unknown: Sequence[Any], live: Sequence[str], agents: Sequence[str]
) -> str:
    """The message for wrong keys: what is missing, what was given that is no agent."""
    import difflib

    parts = []
    if missing:
        parts.append(f"no action for {list(missing)}")
    if unknown:
        hints = []
        for key in unknown:
            close = difflib.get_close_matches(str(key), [str(a) for a in agents], n=1, cutoff=0.4)
            hints.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        parts.append(f"unknown agent key(s) {', '.join(hints)}")
    return (
        "; ".join(parts) + f": give one action per live agent ({list(live)}), keyed by agent id "
        f"as PettingZoo's parallel API expects (agent ids: {list(agents)})"
    )
