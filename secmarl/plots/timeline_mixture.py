"""The timeline of a randomised secure plan (issue 21): the mixture, run by run, and what the
policy-aware intruder believes.

Top panel: one block of rows per run of the mixture (``run j`` with its probability; the run
flown, when given, is marked), one row per agent, one column per step ``0 .. T0 + P - 1``
(``T0`` the longest prefix, ``P`` the lcm of the runs' cycles: from ``T0`` on every column
repeats with period ``P``).  A cell names the region, is filled with its observation colour
(:mod:`secmarl.plots.style`) and hatched red when the region is secret; the columns after the
mixture's common split are shaded (the periodic part).  Bottom panel: per agent, the intruder's
current-state posterior ``P(agent in a secret region now | symbols so far)`` along the symbols
of the flown run (run 0 if none is given), with the bound ``theta`` dashed.  For the plans of
:func:`secmarl.plan.opacity.opacity_plan` every run shows the same symbols, so this is the
posterior of every run.  The posterior is computed here from its definition (the runs
consistent with the symbols seen, weighted by their probabilities), exactly.

Examples
--------
>>> from secmarl.scenario import load_scenario
>>> from secmarl.plan.opacity import opacity_plan
>>> sc = load_scenario("example1")
>>> fig = mixture_timeline_figure(sc, opacity_plan(sc, 0.5, laps=(1,)))
>>> fig.axes[0].get_title(loc="left").startswith("example1")
True
"""

from __future__ import annotations

import math
from fractions import Fraction

from secmarl.plots import style
from secmarl.plots.cells import cell as _cell
from secmarl.plots.partition import _symbols, observation_of, secret_of
from secmarl.scenario import Scenario

__all__ = ["mixture_timeline_figure", "mixture_posteriors"]


def _at(prefix, suffix, t: int):
    return prefix[t] if t < len(prefix) else suffix[(t - len(prefix)) % len(suffix)]


def mixture_posteriors(scenario: Scenario, op, run: int, steps: int) -> list[list[Fraction]]:
    """``[t][i]``: agent ``i``'s current-state posterior after the symbols of ``run`` up to ``t``.

    By definition: the runs whose symbols agree with ``run``'s on ``0 .. t``, weighted by their
    probabilities; the secret mass of agent ``i`` at ``t`` over their total.
    """
    agents = len(op.agents)
    obs = [observation_of(scenario, i) for i in range(agents)]
    sec = [secret_of(scenario, i) for i in range(agents)]

    def symbols(r, t):
        q = _at(r.prefix, r.suffix, t)
        return tuple(obs[i][q[i]] for i in range(agents))

    seen = op.runs[run]
    alive = list(range(len(op.runs)))
    out = []
    for t in range(steps):
        want = symbols(seen, t)
        alive = [j for j in alive if symbols(op.runs[j], t) == want]
        mass = sum(op.runs[j].probability for j in alive)
        row = []
        for i in range(agents):
            hit = sum(
                op.runs[j].probability
                for j in alive
                if sec[i][_at(op.runs[j].prefix, op.runs[j].suffix, t)[i]]
            )
            row.append(Fraction(hit) / mass)
        out.append(row)
    return out


def _frac(p: Fraction) -> str:
    """A fraction as ``n/d`` when short, else as a decimal (LP weights have long ones)."""
    p = Fraction(p)
    return f"{p.numerator}/{p.denominator}" if p.denominator <= 1000 else f"{float(p):.4g}"


def mixture_timeline_figure(scenario: Scenario, op, *, flown: int | None = None, title=None):
    """The timeline of the mixture ``op`` (an :class:`~secmarl.plan.opacity.OpacityPlan`).

    Parameters
    ----------
    scenario : Scenario
        The plan's scenario (observations, secrets, region names).
    op : OpacityPlan
        The mixture.
    flown : int, optional
        The index of the run flown (marked; the posterior is read along its symbols).
    title : str, optional
        Figure title (default: scenario, security, theta and the expected cost).
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    runs, agents = op.runs, len(op.agents)
    read = 0 if flown is None else int(flown)
    steps = max(len(r.prefix) for r in runs) + math.lcm(*(len(r.suffix) for r in runs))
    split = len(op.observations.prefix)
    names = [r.name for r in scenario.regions]
    tint = style.observation_colours(_symbols(scenario))
    obs = [observation_of(scenario, i) for i in range(agents)]
    sec = [secret_of(scenario, i) for i in range(agents)]
    rows = len(runs) * agents
    cell_w, cell_h, gap = max(0.42, 8.0 / steps), 0.26, 0.12
    left_in, right_in = 1.9, 0.25
    top_h = rows * cell_h + len(runs) * gap + 0.2
    post_h = 1.7
    width = left_in + right_in + steps * cell_w
    height = 0.65 + top_h + 0.85 + post_h + 0.65
    fig = Figure(figsize=(width, height))
    ax = fig.add_axes(
        (left_in / width, (0.65 + post_h + 0.85) / height, steps * cell_w / width, top_h / height)
    )
    axp = fig.add_axes((left_in / width, 0.65 / height, steps * cell_w / width, post_h / height))
    y = 0.0
    for j, r in enumerate(runs):
        block_top = y
        for i in range(agents):
            for t in range(steps):
                q = _at(r.prefix, r.suffix, t)[i]
                _cell(ax, t, y, names[q], tint[obs[i][q]], secret=sec[i][q])
            ax.text(-0.65, y, op.agents[i], ha="right", va="center", fontsize=style.FONT_SIZE - 2)
            y += 1.0
        label = f"run {j}\np = {_frac(r.probability)}" + ("\nflown" if j == flown else "")
        ax.text(
            -0.65 - 2.4,
            (block_top + y - 1.0) / 2,
            label,
            ha="center",
            va="center",
            fontsize=style.FONT_SIZE - 1,
            weight="bold" if j == flown else "normal",
        )
        y += gap / cell_h
    ax.add_patch(
        Rectangle(
            (split - 0.5, -0.6), steps - split, y + 0.2, facecolor="#000000", alpha=0.05, lw=0
        )
    )
    ax.set_xlim(-0.5, steps - 0.5)
    ax.set_ylim(y - gap / cell_h + 0.5, -0.6)
    ax.set_xticks(range(steps))
    ax.tick_params(labelsize=style.FONT_SIZE - 2, left=False, labelleft=False)
    for side in ("left", "right", "top"):
        ax.spines[side].set_visible(False)
    peak = op.max_posterior
    ax.set_title(
        title
        or (
            f"{scenario.name}: randomised secure plan, security {op.security}, theta "
            f"{op.theta:g}, {len(runs)} runs, E[J] = {op.cost:.4g}"
        ),
        fontsize=style.FONT_SIZE,
        loc="left",
    )
    ax.set_xlabel(
        f"step (shaded: every run is in its cycle from step {split})",
        fontsize=style.FONT_SIZE - 2,
    )
    post = mixture_posteriors(scenario, op, read, steps)
    for i in range(agents):
        axp.step(
            range(steps),
            [float(p[i]) for p in post],
            where="mid",
            color=style.agent_colour(i),
            lw=1.6,
            label=op.agents[i],
            alpha=0.9,
        )
    axp.axhline(op.theta, ls="--", color="#444444", lw=1.0, label=f"theta = {op.theta:g}")
    axp.set_xlim(-0.5, steps - 0.5)
    axp.set_ylim(-0.03, 1.05)
    axp.set_xticks(range(steps))
    axp.tick_params(labelsize=style.FONT_SIZE - 2)
    axp.set_xlabel("step", fontsize=style.FONT_SIZE - 1)
    axp.set_ylabel("posterior", fontsize=style.FONT_SIZE - 1)
    axp.set_title(
        f"intruder who knows the policy: P(secret now | symbols of run {read} so far); "
        f"largest over all prefixes {_frac(peak)}",
        fontsize=style.FONT_SIZE - 1,
        loc="left",
    )
    axp.legend(
        fontsize=style.FONT_SIZE - 2,
        loc="upper right",
        ncol=agents + 1,
        frameon=True,
    )
    axp.grid(axis="y", alpha=0.3)
    return fig
