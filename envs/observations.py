"""What the drones observe: the observation and global-state spaces and their vectors.

The section "Observations" of :mod:`secmarl.envs.secure_drones`: each agent's ``Box(float32)`` of
length ``M n + p + L + S``, its own state, the others' states (in ``possible_agents`` order, the
agent itself skipped), the one-hot region, the region's multi-hot labels and the tracked states
of the task automaton (:meth:`TaskTracker.vector <secmarl.envs.task.TaskTracker.vector>`).
:class:`ObservationModel` builds the spaces once and the observations of every step.

Examples
--------
>>> import numpy as np
>>> from secmarl.envs.task import TaskTracker
>>> from secmarl.ltl import translate
>>> task = TaskTracker(translate("F a"))
>>> model = ObservationModel(
...     ["drone_1", "drone_2"], np.zeros(2), np.ones(2), np.eye(3, 1, dtype=np.float32), task
... )
>>> model.layout["region"], model.layout["labels"]
(slice(4, 7, None), slice(7, 8, None))
>>> x = np.array([[0.5, 0.5], [2.0, 0.0]])
>>> obs = model.observe(x, np.array([0, 2]), frozenset(), frozenset())
>>> obs["drone_2"][:4].tolist()  # own state (clipped to the box), then the other's
[1.0, 0.0, 0.5, 0.5]
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium
import numpy as np

from secmarl.envs.task import TaskTracker

__all__ = ["ObservationModel"]


class ObservationModel:
    """The agents' observation spaces, the global state space and the vectors in them.

    Parameters
    ----------
    agents : sequence of str
        The agent ids (``possible_agents``), ``M`` of them.
    x_low, x_high : numpy.ndarray
        The workspace's bounding box, shape ``(n,)``; states are clipped to it.
    label_matrix : numpy.ndarray
        Multi-hot labels of the ``p`` regions over the ``L`` label names, shape ``(p, L)``.
    task : TaskTracker
        The task automaton (``S`` states).

    Attributes
    ----------
    spaces : dict of str to gymnasium.spaces.Box
        One observation space per agent (the same object on every call of
        ``observation_space``).
    layout : dict of str to slice
        ``own_state``, ``other_states``, ``region``, ``labels``, ``nba``: the observation's slices.
    state_space : gymnasium.spaces.Box
        The global state: all positions (agent order) and the automaton vector.
    low, high : numpy.ndarray
        The observation bounds, float32 (states: the box with a small margin; the rest:
        ``[0, 1]``).
    """

    def __init__(
        self,
        agents: Sequence[str],
        x_low: np.ndarray,
        x_high: np.ndarray,
        label_matrix: np.ndarray,
        task: TaskTracker,
    ) -> None:
        self.agents = tuple(agents)
        self.x_low, self.x_high = x_low, x_high
        self.task = task
        M, n = len(self.agents), len(x_low)
        p, L = label_matrix.shape
        S = task.n_states
        margin = 1e-6 * max(1.0, float(np.max(x_high - x_low)))
        lo_x = np.tile(x_low - margin, M)
        hi_x = np.tile(x_high + margin, M)
        low = np.concatenate([lo_x, np.zeros(p + L + S)]).astype(np.float32)
        high = np.concatenate([hi_x, np.ones(p + L + S)]).astype(np.float32)
        self.low, self.high = low, high
        self.spaces = {a: gymnasium.spaces.Box(low, high, dtype=np.float32) for a in self.agents}
        self.layout = {
            "own_state": slice(0, n),
            "other_states": slice(n, M * n),
            "region": slice(M * n, M * n + p),
            "labels": slice(M * n + p, M * n + p + L),
            "nba": slice(M * n + p + L, M * n + p + L + S),
        }
        self.state_space = gymnasium.spaces.Box(
            np.concatenate([lo_x, np.zeros(S)]).astype(np.float32),
            np.concatenate([hi_x, np.ones(S)]).astype(np.float32),
            dtype=np.float32,
        )
        self._perm = np.array([[i] + [j for j in range(M) if j != i] for i in range(M)])
        self._eye_p = np.eye(p, dtype=np.float32)
        self._label_matrix = label_matrix

    def observe(
        self,
        x: np.ndarray,
        regions: np.ndarray,
        nba: frozenset[int],
        leaders: frozenset[int],
    ) -> dict[str, np.ndarray]:
        """Every agent's observation.

        Parameters
        ----------
        x : numpy.ndarray
            The drones' states, shape ``(M, n)``.
        regions : numpy.ndarray
            Their region indices (``-1`` outside the workspace), shape ``(M,)``.
        nba, leaders : frozenset of int
            The tracked automaton states and those reached by a run with the most accepting
            visits (``TaskTracker.vector``).

        Returns
        -------
        dict of str to numpy.ndarray
            Per agent id, a float32 vector in its observation space (rows of one array).
        """
        M, lay = len(self.agents), self.layout
        rows = np.zeros((M, self.low.shape[0]), dtype=np.float32)
        rows[:, : lay["other_states"].stop] = np.minimum(np.maximum(x, self.x_low), self.x_high)[
            self._perm
        ].reshape(M, -1)
        r = regions
        if r.min() >= 0:
            rows[:, lay["region"]] = self._eye_p[r]
            rows[:, lay["labels"]] = self._label_matrix[r]
        else:
            inside = r >= 0
            rows[inside, lay["region"]] = self._eye_p[r[inside]]
            rows[inside, lay["labels"]] = self._label_matrix[r[inside]]
        rows[:, lay["nba"]] = self.task.vector(nba, leaders)
        return {a: rows[i] for i, a in enumerate(self.agents)}

    def state(self, x: np.ndarray, nba: frozenset[int], leaders: frozenset[int]) -> np.ndarray:
        """Global state: all positions (agent order) and the automaton vector, float32."""
        pos = np.clip(x, self.x_low, self.x_high).reshape(-1)
        return np.concatenate([pos, self.task.vector(nba, leaders)]).astype(np.float32)
