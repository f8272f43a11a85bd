"""Exact zero-order-hold discretisation of the agents' affine dynamics (paper Eq. (1)).

Each drone follows ``x' = A x + B u + b``.  With the input held constant on ``[t_k, t_k + dt)``
the state after one control period is exactly

.. math::

    x_{k+1} = A_d x_k + B_d u_k + c_d, \\qquad
    \\begin{bmatrix} A_d & B_d & c_d \\\\ 0 & I & 0 \\\\ 0 & 0 & 1 \\end{bmatrix}
    = \\exp\\left( dt \\begin{bmatrix} A & B & b \\\\ 0 & 0 & 0 \\\\ 0 & 0 & 0 \\end{bmatrix}
    \\right),

the matrix exponential of the augmented generator (Van Loan).  This is the discretisation the
planner's QP segments are checked with, so a planned input sequence replayed here reproduces the
planned states to rounding error.

Noise (both optional, drawn from the environment's seeded ``np_random``):

* *input disturbance* ``w_u ~ N(0, sigma_u^2 I)`` added to the held input before it acts
  (it passes through ``B_d``, i.e. it is also held over the period);
* *process noise* ``w_x ~ N(0, sigma_x^2 I)`` added to the state at the end of the period.

Examples
--------
>>> import numpy as np
>>> dyn = AffineZOH.from_continuous(np.zeros((1, 1)), np.ones((1, 1)), np.zeros(1), dt=0.5)
>>> dyn.step(np.array([[1.0]]), np.array([[2.0]]))      # x + dt * u for a pure integrator
array([[2.]])
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.linalg import expm

__all__ = ["AffineZOH", "zoh", "NoiseModel"]


def zoh(
    A: np.ndarray, B: np.ndarray, b: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation ``(A_d, B_d, c_d)`` of ``x' = A x + B u + b`` over ``dt``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    b : ndarray, shape (n,)
    dt : float
        Hold period, positive.

    Returns
    -------
    A_d : ndarray, shape (n, n)
    B_d : ndarray, shape (n, m)
    c_d : ndarray, shape (n,)

    Raises
    ------
    ValueError
        On inconsistent shapes or a non-positive ``dt``.

    Examples
    --------
    >>> Ad, Bd, cd = zoh(np.array([[-1.0]]), np.array([[1.0]]), np.array([0.0]), 1.0)
    >>> bool(np.isclose(Ad[0, 0], np.exp(-1.0))), bool(np.isclose(Bd[0, 0], 1 - np.exp(-1.0)))
    (True, True)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    b = np.asarray(b, dtype=float).reshape(-1)
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or b.shape != (n,):
        raise ValueError(
            f"dynamics shapes do not match: A {A.shape}, B {B.shape}, b {b.shape} (n = {n})"
        )
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    m = B.shape[1]
    gen = np.zeros((n + m + 1, n + m + 1))
    gen[:n, :n] = A
    gen[:n, n : n + m] = B
    gen[:n, n + m] = b
    phi = expm(gen * dt)
    return phi[:n, :n].copy(), phi[:n, n : n + m].copy(), phi[:n, n + m].copy()


@dataclass(frozen=True, eq=False)
class AffineZOH:
    """Discrete-time affine maps of ``M`` agents, stacked for vectorised stepping.

    Attributes
    ----------
    Ad : ndarray, shape (M, n, n)
    Bd : ndarray, shape (M, n, m)
    cd : ndarray, shape (M, n)
    dt : float
    """

    Ad: np.ndarray
    Bd: np.ndarray
    cd: np.ndarray
    dt: float

    @classmethod
    def from_continuous(cls, A: np.ndarray, B: np.ndarray, b: np.ndarray, dt: float) -> AffineZOH:
        """One agent's exact ZOH map (shapes get a leading agent axis of length 1)."""
        Ad, Bd, cd = zoh(A, B, b, dt)
        return cls(Ad[None], Bd[None], cd[None], float(dt))

    @classmethod
    def from_agents(cls, agents, dt: float) -> AffineZOH:
        """Stack the exact ZOH maps of scenario agents (objects with ``A``, ``B``, ``b``)."""
        maps = [zoh(a.A, a.B, a.b, dt) for a in agents]
        shapes = {(m[0].shape, m[1].shape) for m in maps}
        if len(shapes) != 1:
            raise ValueError(f"all agents must share state and input dimensions, got {shapes}")
        return cls(
            np.stack([m[0] for m in maps]),
            np.stack([m[1] for m in maps]),
            np.stack([m[2] for m in maps]),
            float(dt),
        )

    @property
    def n_agents(self) -> int:
        """Number of stacked agents ``M``."""
        return self.Ad.shape[0]

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Exact state after one period: ``x_{k+1} = A_d x_k + B_d u_k + c_d`` per agent.

        Parameters
        ----------
        x : ndarray, shape (M, n)
        u : ndarray, shape (M, m)

        Returns
        -------
        ndarray, shape (M, n)
        """
        big_a, big_b, c = self._blocks
        return (big_a @ x.reshape(-1) + big_b @ u.reshape(-1) + c).reshape(x.shape)

    @cached_property
    def _blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block-diagonal ``A_d``, ``B_d`` of all agents and the stacked ``c_d`` (one product)."""
        from scipy.linalg import block_diag

        return block_diag(*self.Ad), block_diag(*self.Bd), self.cd.reshape(-1)

    def rollout(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States ``x_0 .. x_K`` under inputs ``u_0 .. u_{K-1}`` (shape ``(K, M, m)``)."""
        out = np.empty((u.shape[0] + 1, *np.shape(x0)))
        out[0] = x0
        for k in range(u.shape[0]):
            out[k + 1] = self.step(out[k], u[k])
        return out


@dataclass(frozen=True)
class NoiseModel:
    """Gaussian input disturbance and process noise (standard deviations, per component).

    Attributes
    ----------
    process_noise : float
        Standard deviation of the additive state noise at the end of each period.
    input_disturbance : float
        Standard deviation of the additive disturbance on the held input.
    """

    process_noise: float = 0.0
    input_disturbance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("process_noise", "input_disturbance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")

    @property
    def active(self) -> bool:
        """Whether any noise is drawn."""
        return self.process_noise > 0 or self.input_disturbance > 0

    def disturb_input(self, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``u + w_u`` (``u`` itself when the disturbance is off, no random draw)."""
        if self.input_disturbance <= 0:
            return u
        return u + rng.normal(0.0, self.input_disturbance, size=u.shape)

    def perturb_state(self, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``x + w_x`` (``x`` itself when process noise is off, no random draw)."""
        if self.process_noise <= 0:
            return x
        return x + rng.normal(0.0, self.process_noise, size=x.shape)
