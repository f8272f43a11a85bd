"""The exact policy-aware observer: posteriors of a mixture of lassos (issue 21).

Definitions 5-6 are possibilistic: they ask that *some* indistinguishable copy exists.  An
intruder who knows the policy does better: it conditions on what it saw.  A stochastic policy
here is a finite mixture of lassos, ``[(p_j, (prefix_j, suffix_j)), ...]``: run ``j`` is
``prefix_j suffix_j^omega`` over global states and is drawn with probability ``p_j``.  At every
step ``t`` the intruder sees the global observation ``o(t) = (H_1(q_1(t)), ..., H_M(q_M(t)))``.
For every agent ``i`` and every observation prefix ``o(0..t)`` of positive probability,
:func:`posterior` computes

* the *current* posterior ``P(q_i(t) in Q_S^i | o(0..t))``,
* the *visit* posterior ``P(q_i(s) in Q_S^i for some s <= t | o(0..t))``,
* the *Type-B* reading ``P(q_i(t) in Q_S^i and no other agent shows H_i(q_i(t)) | o(0..t))``,

exactly (``exact=True``: :class:`fractions.Fraction`; else floats).  With ``switches=True``
the observation of step ``t >= 1`` also holds the security game's step flag
``q(t) != q(t - 1)`` (some agent switched region; docs/opacity.md, "The step flag").

**All prefixes, finitely.**  Let ``T0 = max_j |prefix_j|`` and ``P = lcm_j |suffix_j|``.  From
``T0`` on, every run's state, hence its observation and secret indicators, is periodic with
period ``P``.  The runs consistent with ``o(0..t)`` are those whose observations agree with
``o`` on ``[0, t]``; for ``t >= T0 + P - 1`` agreement on ``[T0, T0 + P)`` already implies
agreement forever, so the partition of the runs by observation prefix no longer changes.  So for
``t >= T0 + 2P - 1`` the node of the observation tree at ``t`` has the runs, the current and
Type-B indicators of the node at ``t - P``, and the visit indicators (monotone, every secret
of a cycle visited within one period) are those of the node at ``T0 + P - 1``.  Every posterior
of every prefix of positive probability is therefore one of those of the steps
``0 .. T0 + 2P - 2``, which is what :func:`posterior_nodes` enumerates.

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
>>> w = WTS(agent="a", states=("A", "B", "C"), initial=(0,),
...         transitions=(Transition(0, 1, 1.0), Transition(0, 2, 1.0), Transition(1, 0, 1.0),
...                      Transition(2, 0, 1.0)),
...         labels=(frozenset(), frozenset(), frozenset()), observations=("x", "y", "y"),
...         secret=(False, True, False))
>>> rep = posterior([w], [(0.5, ((), ((0,), (1,)))), (0.5, ((), ((0,), (2,))))])
>>> rep.current[0].value, rep.current[0].step
(0.5, 1)
>>> posterior([w], [(1.0, ((), ((0,), (1,))))]).current[0].value   # deterministic: read off
1.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from numbers import Real

from secmarl.abstraction.gwts import GlobalState
from secmarl.abstraction.wts import WTS
from secmarl.errors import InputError

__all__ = [
    "Lasso",
    "PosteriorNode",
    "PosteriorPeak",
    "PosteriorReport",
    "ObservedScore",
    "posterior",
    "posterior_nodes",
    "score_observations",
    "observations_of",
    "MAX_HORIZON",
]

Lasso = tuple[tuple[GlobalState, ...], tuple[GlobalState, ...]]
"""``(prefix, suffix)``: the run ``prefix suffix^omega``."""

#: Largest number of steps ``T0 + 2P - 1`` :func:`posterior_nodes` accepts to enumerate.
MAX_HORIZON = 200_000

KINDS = ("current", "visit", "type_b")


@dataclass(frozen=True)
class PosteriorNode:
    """One node of the observation-prefix tree: a prefix ``o(0..step)`` of positive probability.

    Attributes
    ----------
    step : int
        ``t``.
    parent : int or None
        Index (in :func:`posterior_nodes`' result) of the node of ``o(0..t-1)``.
    observation : tuple of str
        ``o(t)``, the last global observation of the prefix.
    runs : tuple of int
        Indices of the mixture's runs consistent with the prefix.
    mass : Fraction or float
        ``P(o(0..t))``.
    current, visit, type_b : tuple
        Per agent, the three posteriors (see the module docstring).
    switched : bool or None
        With ``switches=True``: the step flag of ``o(t)`` (some agent switched region between
        ``t - 1`` and ``t``; ``None`` at step 0).  ``None`` without it.
    """

    step: int
    parent: int | None
    observation: tuple[str, ...]
    runs: tuple[int, ...]
    mass: Real
    current: tuple[Real, ...]
    visit: tuple[Real, ...]
    type_b: tuple[Real, ...]
    switched: bool | None = None


@dataclass(frozen=True)
class PosteriorPeak:
    """Where a posterior is largest: its value, the step, the prefix and the runs there."""

    agent: str
    kind: str
    value: Real
    step: int
    observations: tuple[tuple[str, ...], ...]
    runs: tuple[int, ...]
    secret_runs: tuple[int, ...]


@dataclass(frozen=True)
class PosteriorReport:
    """Result of :func:`posterior`: the largest posterior per agent and kind, and where.

    ``current[i]``, ``visit[i]``, ``type_b[i]`` are the peaks of agent ``i`` (the earliest node
    attaining the maximum); ``horizon`` is ``T0 + 2P - 1`` (steps enumerated), ``period`` is
    ``P``, ``nodes`` the number of tree nodes enumerated.
    """

    agents: tuple[str, ...]
    current: tuple[PosteriorPeak, ...]
    visit: tuple[PosteriorPeak, ...]
    type_b: tuple[PosteriorPeak, ...]
    horizon: int
    period: int
    nodes: int

    @property
    def max_current(self) -> Real:
        """The largest current-state posterior over all agents and prefixes."""
        return max(p.value for p in self.current)


@dataclass(frozen=True)
class ObservedScore:
    """Result of :func:`score_observations` for one observed sequence.

    ``per_step[t]`` holds the per-agent current posteriors after ``o(0..t)`` (for the steps of
    positive probability); ``consistent`` is False when the sequence has probability 0 under
    the policy from step ``inconsistent_at`` on (posteriors undefined after it); ``peak`` is
    the largest current posterior reached and ``peak_agent``, ``peak_step`` where.
    """

    per_step: tuple[tuple[Real, ...], ...]
    consistent: bool
    inconsistent_at: int | None
    peak: Real
    peak_agent: str | None
    peak_step: int | None
    visit: tuple[Real, ...]


def _check_mixture(wts: Sequence[WTS], mixture, exact: bool) -> tuple[list, list[Lasso]]:
    if not mixture:
        raise InputError("the mixture has no run", field="mixture")
    probs, runs = [], []
    for j, item in enumerate(mixture):
        try:
            p, run = item
            prefix, suffix = run
        except (TypeError, ValueError):
            raise InputError(
                "each entry must be (probability, (prefix, suffix))", field=f"mixture[{j}]"
            ) from None
        prefix = tuple(tuple(int(x) for x in q) for q in prefix)
        suffix = tuple(tuple(int(x) for x in q) for q in suffix)
        if not suffix:
            raise InputError("the suffix must not be empty", field=f"mixture[{j}]")
        for q in prefix + suffix:
            if len(q) != len(wts) or any(
                not 0 <= x < w.n_states for x, w in zip(q, wts, strict=False)
            ):
                raise InputError(f"state {q} is not a global state", field=f"mixture[{j}]")
        if isinstance(p, bool) or not isinstance(p, Real) or not (0 <= p <= 1):
            raise InputError(f"probability {p!r} outside [0, 1]", field=f"mixture[{j}]")
        probs.append(Fraction(p) if exact else float(p))
        runs.append((prefix, suffix))
    total = sum(probs)
    if total <= 0:
        raise InputError("the probabilities sum to 0", field="mixture")
    if exact and total != 1 or not exact and abs(total - 1.0) > 1e-9:
        raise InputError(f"the probabilities sum to {float(total)!r}, not 1", field="mixture")
    return probs, runs


def _state(run: Lasso, t: int) -> GlobalState:
    prefix, suffix = run
    return prefix[t] if t < len(prefix) else suffix[(t - len(prefix)) % len(suffix)]


def observations_of(wts: Sequence[WTS], states: Sequence[GlobalState]) -> list[tuple[str, ...]]:
    """The global observations ``H_g(q)`` of a sequence of global states."""
    return [tuple(w.observations[x] for w, x in zip(wts, q, strict=True)) for q in states]


def _type_b_exposed(wts: Sequence[WTS], q: GlobalState, i: int) -> bool:
    if not wts[i].secret[q[i]]:
        return False
    sym = wts[i].observations[q[i]]
    return not any(wts[k].observations[q[k]] == sym for k in range(len(q)) if k != i)


def _switched(run: Lasso, t: int) -> bool | None:
    """The step flag at ``t``: some agent's region at ``t`` differs from ``t - 1``'s."""
    return None if t == 0 else _state(run, t) != _state(run, t - 1)


def posterior_nodes(
    wts: Sequence[WTS], mixture, *, exact: bool = False, switches: bool = False
) -> tuple[tuple[PosteriorNode, ...], int, int]:
    """Every node of the observation-prefix tree up to ``T0 + 2P - 2`` (module docstring).

    ``switches=True``: the observation of step ``t >= 1`` also holds the step flag
    ``q(t) != q(t - 1)`` (the security game's discrete-step flag: *some* agent switched
    region).  The pair ``(q(t - 1), q(t))`` is periodic from ``T0 + 1`` on, so the tree is
    enumerated up to ``T0 + 2P - 1`` (``T0`` read as ``T0 + 1``).

    Returns
    -------
    nodes : tuple of PosteriorNode
        In order of steps; nodes of zero probability are left out.
    horizon, period : int
        ``T0 + 2P - 1`` and ``P``.
    """
    wts = tuple(wts)
    probs, runs = _check_mixture(wts, mixture, exact)
    t0 = max(len(p) for p, _ in runs) + int(bool(switches))
    period = math.lcm(*(len(s) for _, s in runs))
    horizon = t0 + 2 * period - 1
    if horizon > MAX_HORIZON:
        raise InputError(
            f"the mixture needs {horizon} steps (prefixes up to {t0}, period lcm {period}); "
            f"more than {MAX_HORIZON}",
            field="mixture",
        )
    m = len(wts)
    live = [j for j in range(len(runs)) if probs[j] > 0]
    zero = Fraction(0) if exact else 0.0
    visited = {j: [False] * m for j in live}
    nodes: list[PosteriorNode] = []
    groups: list[tuple[int | None, list[int]]] = [(None, live)]
    for t in range(horizon):
        states = {j: _state(runs[j], t) for j in live}
        for j in live:
            for i in range(m):
                visited[j][i] = visited[j][i] or wts[i].secret[states[j][i]]
        new_groups: list[tuple[int | None, list[int]]] = []
        for parent, members in groups:
            split: dict[tuple, list[int]] = {}
            for j in members:
                flag = _switched(runs[j], t) if switches else None
                split.setdefault((observations_of(wts, [states[j]])[0], flag), []).append(j)
            for (obs, flag), sub in split.items():
                mass = sum((probs[j] for j in sub), zero)
                cur, vis, tb = [], [], []
                for i in range(m):
                    cur.append(sum((probs[j] for j in sub if wts[i].secret[states[j][i]]), zero))
                    vis.append(sum((probs[j] for j in sub if visited[j][i]), zero))
                    tb.append(
                        sum((probs[j] for j in sub if _type_b_exposed(wts, states[j], i)), zero)
                    )
                nodes.append(
                    PosteriorNode(
                        step=t,
                        parent=parent,
                        observation=obs,
                        runs=tuple(sub),
                        mass=mass,
                        current=tuple(c / mass for c in cur),
                        visit=tuple(v / mass for v in vis),
                        type_b=tuple(b / mass for b in tb),
                        switched=flag,
                    )
                )
                new_groups.append((len(nodes) - 1, sub))
        groups = new_groups
    return tuple(nodes), horizon, period


def _prefix_of(nodes: Sequence[PosteriorNode], k: int) -> tuple[tuple[str, ...], ...]:
    out = []
    while k is not None:
        out.append(nodes[k].observation)
        k = nodes[k].parent
    return tuple(reversed(out))


def posterior(
    wts: Sequence[WTS], mixture, *, exact: bool = False, switches: bool = False
) -> PosteriorReport:
    """The largest posteriors of a mixture of lassos, per agent, over all observation prefixes.

    Parameters
    ----------
    wts : sequence of WTS
        The agents' transition systems (``observations``, ``secret``).
    mixture : sequence of (probability, (prefix, suffix))
        The policy; the probabilities sum to 1 and the lassos are over global states.
    exact : bool
        Compute with :class:`fractions.Fraction` (floats converted exactly).
    switches : bool
        The intruder also sees the step flag (:func:`posterior_nodes`); ``observations`` of
        the peaks stay the symbols.

    Returns
    -------
    PosteriorReport

    Raises
    ------
    InputError
        A malformed mixture (no run, probabilities not summing to 1, unknown states).
    """
    wts = tuple(wts)
    nodes, horizon, period = posterior_nodes(wts, mixture, exact=exact, switches=switches)
    runs = [run for _, run in mixture]
    peaks: dict[str, list[PosteriorPeak]] = {k: [] for k in KINDS}
    for i, w in enumerate(wts):
        for kind in KINDS:
            best = max(range(len(nodes)), key=lambda k: (getattr(nodes[k], kind)[i], -k))
            node = nodes[best]
            if kind == "current":
                secret = tuple(j for j in node.runs if w.secret[_state(runs[j], node.step)[i]])
            elif kind == "type_b":
                secret = tuple(
                    j for j in node.runs if _type_b_exposed(wts, _state(runs[j], node.step), i)
                )
            else:
                secret = tuple(
                    j
                    for j in node.runs
                    if any(w.secret[_state(runs[j], s)[i]] for s in range(node.step + 1))
                )
            peaks[kind].append(
                PosteriorPeak(
                    agent=w.agent,
                    kind=kind,
                    value=getattr(node, kind)[i],
                    step=node.step,
                    observations=_prefix_of(nodes, best),
                    runs=node.runs,
                    secret_runs=secret,
                )
            )
    return PosteriorReport(
        agents=tuple(w.agent for w in wts),
        current=tuple(peaks["current"]),
        visit=tuple(peaks["visit"]),
        type_b=tuple(peaks["type_b"]),
        horizon=horizon,
        period=period,
        nodes=len(nodes),
    )


def score_observations(
    wts: Sequence[WTS],
    mixture,
    observed: Sequence[Sequence[str]],
    *,
    exact: bool = False,
    switched: Sequence[bool] | None = None,
) -> ObservedScore:
    """Score one observed sequence (e.g. a logged rollout's) against the policy.

    Parameters
    ----------
    wts, mixture, exact
        As for :func:`posterior`.
    observed : sequence of tuple of str
        ``o(0), o(1), ...``: the global observation at each step (one symbol per agent);
        :func:`observations_of` turns a discrete path into it.
    switched : sequence of bool, optional
        The step flags seen with it (``switched[t]``: some agent's region at ``t`` differs from
        ``t - 1``'s; ``switched[0]`` is ignored), for an intruder who also sees the security
        game's step flag (``posterior(..., switches=True)``); ``None``: symbols only.

    Returns
    -------
    ObservedScore
        The current posterior of every agent after every prefix, the largest and where, and
        from which step on the sequence has probability 0 under the policy (if it does).
    """
    wts = tuple(wts)
    probs, runs = _check_mixture(wts, mixture, exact)
    m = len(wts)
    zero = Fraction(0) if exact else 0.0
    alive = [j for j in range(len(runs)) if probs[j] > 0]
    visited = {j: [False] * m for j in alive}
    per_step: list[tuple[Real, ...]] = []
    visit: tuple[Real, ...] = tuple(zero for _ in range(m))
    peak, peak_agent, peak_step = zero, None, None
    inconsistent = None
    for t, o in enumerate(observed):
        o = tuple(o)
        if len(o) != m:
            raise InputError(f"step {t}: {len(o)} symbols for {m} agents", field="observed")
        states = {j: _state(runs[j], t) for j in alive}
        alive = [j for j in alive if observations_of(wts, [states[j]])[0] == o]
        if switched is not None and t > 0:
            if t >= len(switched):
                raise InputError(f"has no flag for step {t}", field="switched")
            alive = [j for j in alive if _switched(runs[j], t) == bool(switched[t])]
        if not alive:
            inconsistent = t
            break
        mass = sum((probs[j] for j in alive), zero)
        row = []
        for i in range(m):
            for j in alive:
                visited[j][i] = visited[j][i] or wts[i].secret[states[j][i]]
            row.append(sum((probs[j] for j in alive if wts[i].secret[states[j][i]]), zero) / mass)
            if row[-1] > peak:
                peak, peak_agent, peak_step = row[-1], wts[i].agent, t
        visit = tuple(
            sum((probs[j] for j in alive if visited[j][i]), zero) / mass for i in range(m)
        )
        per_step.append(tuple(row))
    return ObservedScore(
        per_step=tuple(per_step),
        consistent=inconsistent is None,
        inconsistent_at=inconsistent,
        peak=peak,
        peak_agent=peak_agent,
        peak_step=peak_step,
        visit=visit,
    )
