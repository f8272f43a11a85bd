"""The security argument of a plan, step by step: a timeline per agent.

One column per step of the run ``prefix + suffix`` (the suffix lap shaded: it repeats forever),
and per agent up to four rows: the real agent's region, its observation ``H_i``, the copy's
observation and the copy's region.  Cells are filled with the observation colour of
:mod:`secmarl.plots.style`; a secret region (``Q_S^i``) is hatched red.  Between the two observation
rows an ``=`` says the intruder sees the same symbol from the real agent and its copy (``≠`` in
red if not).  Reading a column:

* **Type-A** (Definition 5) holds when every column shows ``=`` and, wherever the real agent is
  in a secret region, the copy is not (such copy cells get a green frame; a red frame marks a
  copy that is secret too);
* **Type-B** (Definition 6) holds when, in every column where some agent is secret, another
  agent produces the same observation: the bottom row names the pair (``1~2``: agent 1 is
  secret and agent 2 shows the same symbol), or ``!1`` in red when nobody covers agent 1.

Works for abstract and geometric scenarios (only regions and observations are drawn).

Examples
--------
>>> from secmarl.scenario import load_scenario
>>> from secmarl.plan import plan
>>> sc = load_scenario("example1")
>>> fig = timeline_figure(sc, plan(sc, security="AB"))
>>> fig.axes[0].get_title().startswith("example1")
True
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from secmarl.plots import style
from secmarl.plots.cells import cell as _cell
from secmarl.plots.partition import _symbols, observation_of, secret_of
from secmarl.scenario import Scenario

__all__ = ["timeline_figure", "type_b_witnesses"]

_OK, _BAD = "#1a9641", "#d7191c"


def type_b_witnesses(scenario: Scenario, state: Sequence[int]) -> list[tuple[int, int | None]]:
    """Per secret agent of the global ``state``: ``(agent, another agent with its observation)``.

    ``None`` as the partner when no other agent shares the secret agent's observation (a Type-B
    violation, Definition 6).
    """
    obs = [observation_of(scenario, i)[q] for i, q in enumerate(state)]
    out = []
    for i, q in enumerate(state):
        if secret_of(scenario, i)[q]:
            partner = next((k for k in range(len(state)) if k != i and obs[k] == obs[i]), None)
            out.append((i, partner))
    return out


def _caption(dt: float | None, has_copy: bool, width_in: float) -> str:
    import textwrap

    head = "step j" + (f" (time j x {dt:g} s)" if dt is not None else "")
    parts = []
    if has_copy:
        parts.append(
            "Type-A (Def. 5): '=' in every column, and whenever the real agent is secret "
            "(hatched) its copy is not (green frame; red: the copy is secret too)."
        )
    parts.append(
        "Type-B (Def. 6): 'a~b' = agent a is secret and agent b shows the same observation; "
        "'!a' = no other agent does."
    )
    chars = max(40, int((width_in - 0.4) * 72 / (0.62 * (style.FONT_SIZE - 1))))
    return "\n".join([head] + [line for p in parts for line in textwrap.wrap(p, chars)])


def timeline_figure(scenario: Scenario, plan, *, title: str | None = None):
    """The timeline of ``plan`` (a :class:`secmarl.plan.Plan`) as a ``Figure``.

    Parameters
    ----------
    scenario : Scenario
        The plan's scenario (observations, secrets, region names).
    plan : Plan or OpacityPlan
        ``prefix``, ``suffix`` and, with Type-A, ``copy_prefix`` / ``copy_suffix``; a
        randomised plan (:class:`~secmarl.plan.opacity.OpacityPlan`) is drawn by
        :func:`secmarl.plots.timeline_mixture.mixture_timeline_figure`.
    title : str, optional
        Figure title (default: scenario, security and cost).
    """
    from secmarl.plan.opacity import OpacityPlan

    if isinstance(plan, OpacityPlan):  # a randomised plan: the mixture's timeline
        from secmarl.plots.timeline_mixture import mixture_timeline_figure

        return mixture_timeline_figure(scenario, plan, title=title)
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    real = [tuple(q) for q in plan.prefix] + [tuple(q) for q in plan.suffix]
    has_copy = plan.copy_prefix is not None and plan.copy_suffix is not None
    copy = (
        [tuple(q) for q in plan.copy_prefix] + [tuple(q) for q in plan.copy_suffix]
        if has_copy
        else None
    )
    N, M, k = len(real), len(real[0]), len(plan.prefix)
    names = [r.name for r in scenario.regions]
    tint = style.observation_colours(_symbols(scenario))
    rows_per = 4 if has_copy else 2
    labels: list[str] = []
    y = 0.0
    fig = Figure(
        figsize=(max(6.0, 2.2 + 0.62 * (N + 1)), 1.3 + 0.34 * (M * (rows_per + 0.6) + 2.2)),
        layout="constrained",
    )
    ax = fig.add_subplot()
    ticks: list[float] = []
    dt = scenario.control.horizon if scenario.kind == "geometric" else None
    for i in range(M):
        obs, sec = observation_of(scenario, i), secret_of(scenario, i)
        agent = scenario.agents[i].name
        rows = [("region", real)] + (
            [("obs", real), ("obs", copy), ("region", copy)] if has_copy else [("obs", real)]
        )
        row_names = [f"{agent} real", "H(real)"] + (
            ["H(copy)", f"{agent} copy"] if has_copy else []
        )
        for r, ((what, seq), rname) in enumerate(zip(rows, row_names, strict=True)):
            for j in range(N):
                q = seq[j][i]
                is_copy = has_copy and seq is copy
                if what == "region":
                    frame = None
                    if is_copy and sec[real[j][i]]:
                        frame = _BAD if sec[q] else _OK
                    _cell(ax, j, y, names[q], tint[obs[q]], secret=sec[q], frame=frame, bold=sec[q])
                else:
                    _cell(ax, j, y, obs[q], tint[obs[q]])
            ticks.append(y)
            labels.append(rname)
            if has_copy and r == 1:  # between H(real) and H(copy)
                for j in range(N):
                    same = obs[real[j][i]] == obs[copy[j][i]]
                    ax.text(
                        j,
                        y + 0.5,
                        "=" if same else "≠",
                        ha="center",
                        va="center",
                        fontsize=style.FONT_SIZE,
                        color=_OK if same else _BAD,
                        weight="bold",
                        zorder=6,
                    )
            y += 1.0
        y += 0.6
    for j in range(N):
        wit = type_b_witnesses(scenario, real[j])
        text = " ".join(f"{a + 1}~{b + 1}" if b is not None else f"!{a + 1}" for a, b in wit) or "-"
        bad = any(b is None for _, b in wit)
        ax.text(
            j,
            y,
            text,
            ha="center",
            va="center",
            fontsize=style.FONT_SIZE - 1,
            color=_BAD if bad else (_OK if wit else "#666666"),
            weight="bold" if wit else "normal",
        )
    ticks.append(y)
    labels.append("Type-B: secret~same H")
    top = -0.9
    ax.add_patch(
        Rectangle(
            (k - 0.5, top), N - k, y + 0.5 - top, facecolor="#eeeeee", edgecolor="none", zorder=-1
        )
    )
    for a, b, text in ((0, k, "prefix"), (k, N, "suffix lap\n(repeats forever)")):
        if b > a:
            ax.plot([a - 0.45, b - 0.55], [top + 0.05] * 2, color="#444444", lw=1.0)
            ax.text(
                (a + b - 1) / 2,
                top - 0.05,
                text,
                ha="center",
                va="bottom",
                fontsize=style.FONT_SIZE,
            )
    ax.annotate(
        "",
        xy=(k - 0.45, y + 0.55),
        xytext=(N - 0.55, y + 0.55),
        arrowprops={"arrowstyle": "-|>", "connectionstyle": "arc3,rad=-0.2", "color": "#444444"},
    )
    ax.text(
        (k + N - 1) / 2,
        y + 1.5,
        f"back to step {k}",
        ha="center",
        va="center",
        fontsize=style.FONT_SIZE - 2,
    )
    ax.set_xlim(-0.6, N - 0.4)
    ax.set_ylim(y + 1.8, top - 1.1)
    ax.set_yticks(ticks, labels, fontsize=style.FONT_SIZE - 1)
    ax.set_xticks(
        np.arange(N),
        [f"{j}" + (f"\n{j * dt:g} s" if dt is not None else "") for j in range(N)],
        fontsize=style.FONT_SIZE - 2,
    )
    ax.set_xlabel(_caption(dt, has_copy, fig.get_figwidth()), fontsize=style.FONT_SIZE - 1)
    ax.tick_params(length=0)
    colours = [c for i in range(M) for c in [style.agent_colour(i)] * rows_per] + ["black"]
    for lab, c in zip(ax.get_yticklabels(), colours, strict=True):
        lab.set_color(c)
    for side in ("top", "right", "left", "bottom"):
        ax.spines[side].set_visible(False)
    if title is None:
        title = f"{scenario.name}: security {plan.security}, J = {plan.cost:.4g}"
    ax.set_title(title, fontsize=style.FONT_SIZE + 1)
    return fig
