"""The comparison figure: bars of the verified outcomes, learning curves of the learners.

:func:`plot_comparison` writes the ``comparison.png`` of :func:`secmarl.rl.compare.compare`.
Top left: bars of the task, LTL, Type-A, Type-B and detection rates with their 95% intervals.
Top right: accepting automaton visits per episode over training (dashed: the evaluated value of
the policies without a learning curve, such as the reference and random policies).  Bottom: the
learners' learning curves (``learning_curve.csv``, :data:`secmarl.rl.records.CURVE_FIELDS`) over
training steps, task (verified LTL, LTL3 violated, run of the abstraction) and security (Type-A,
Type-B, intruder detection); with several training seeds, their mean with a min-max band.

matplotlib and NumPy are imported when the figure is drawn.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from secmarl.util.atomic import atomic_path

__all__ = ["plot_comparison"]

_BAR_KEYS = (
    ("task_rate", "task"),
    ("secure_task_rate", "secure task"),
    ("ltl_rate", "LTL"),
    ("type_a_rate", "Type-A"),
    ("type_b_rate", "Type-B"),
    ("detection_rate", "detected"),
)
_TASK_CURVES = (
    ("task_rate", "task (>=K laps, safe)", "-"),
    ("ltl_rate", "LTL", "-."),
    ("ltl3_violated_rate", "LTL3 violated", ":"),
    ("valid_rate", "run of the abstraction", "--"),
)
_SECURITY_CURVES = (
    ("type_a_rate", "Type-A", "-"),
    ("type_b_rate", "Type-B", "--"),
    ("detection_rate", "detected", ":"),
)


def _read_curve(path: Path) -> dict[str, list[float]]:
    import csv

    if not path.is_file():
        return {}
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def _seeded(read: Mapping[str, Any]) -> bool:
    return any(n > 1 for _, _, _, n in read.values())


def _mean_curve(paths: Path | str | Sequence[Path | str]):
    """``(mean, low, high, n)`` of the learning curves of ``n`` training seeds, per column
    (min and max over seeds as the band), cut to the points all runs have."""
    import numpy as np

    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    curves = [c for c in (_read_curve(Path(p)) for p in paths) if c.get("steps")]
    if not curves:
        return {}, {}, {}, 0
    length = min(len(c["steps"]) for c in curves)
    keys = [k for k in curves[0] if all(k in c for c in curves)]
    stack = {k: np.array([c[k][:length] for c in curves], dtype=float) for k in keys}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-nan columns stay nan
        mean = {k: np.nanmean(v, axis=0).tolist() for k, v in stack.items()}
        low = {k: np.nanmin(v, axis=0).tolist() for k, v in stack.items()}
        high = {k: np.nanmax(v, axis=0).tolist() for k, v in stack.items()}
    return mean, low, high, len(curves)


def plot_comparison(
    policies: Mapping[str, Mapping[str, Any]],
    curves: Mapping[str, Path | Sequence[Path]],
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """Write the comparison figure (labelled bars with 95% intervals, learning curves).

    ``curves`` maps a learner to its ``learning_curve.csv`` or to one per training seed (then
    the mean is drawn with a min-max band over the seeds).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(2, 2, figsize=(17, 10), constrained_layout=True)
    (ax_bar, ax_acc), (ax_task, ax_sec) = axes
    names = list(policies)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {name: colours[k % len(colours)] for k, name in enumerate(names)}
    for k, name in enumerate(curves):
        colour.setdefault(name, colours[(len(names) + k) % len(colours)])

    width = 0.8 / max(1, len(names))
    x = np.arange(len(_BAR_KEYS))
    for k, name in enumerate(names):
        rec = policies[name]
        vals = np.array([rec[key] for key, _ in _BAR_KEYS], dtype=float)
        lo = np.array([rec[f"{key}_ci95"][0] for key, _ in _BAR_KEYS], dtype=float)
        hi = np.array([rec[f"{key}_ci95"][1] for key, _ in _BAR_KEYS], dtype=float)
        yerr = np.vstack([np.clip(vals - lo, 0, None), np.clip(hi - vals, 0, None)])
        bars = ax_bar.bar(
            x + (k - (len(names) - 1) / 2) * width,
            np.nan_to_num(vals),
            width,
            yerr=np.nan_to_num(yerr),
            capsize=3,
            color=colour[name],
            label=f"{name} (n={rec['episodes']})",
        )
        ax_bar.bar_label(
            bars,
            labels=["–" if not np.isfinite(v) else f"{100 * v:.0f}" for v in vals],
            padding=2,
            fontsize=6,
            rotation=90,
        )
    ax_bar.set_xticks(x, [label for _, label in _BAR_KEYS])
    ax_bar.set_ylim(0, 1.18)
    ax_bar.set_ylabel("fraction of evaluation episodes")
    seeded = any(len(rec.get("training_seeds", [])) > 1 for rec in policies.values())
    ax_bar.set_title(
        "verified outcomes in %\n(95% intervals: "
        + ("bootstrap over training seeds for learners,\n" if seeded else "")
        + "Wilson over episodes otherwise)"
    )
    ax_bar.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))

    read = {name: _mean_curve(p) for name, p in curves.items()}
    for ax, keys, title_ in (
        (ax_task, _TASK_CURVES, "learning curves: task (verifier)"),
        (ax_sec, _SECURITY_CURVES, "learning curves: security (verifier, intruder)"),
    ):
        for k, (name, (curve, low, high, n)) in enumerate(read.items()):
            if not curve.get("steps"):
                continue
            # runs with equal rates would hide each other: shift each run's curves a little
            shift = 0.015 * (k - (len(read) - 1) / 2)
            for j, (key, label, style) in enumerate(keys):
                if key in curve:
                    ax.plot(
                        curve["steps"],
                        np.asarray(curve[key], dtype=float) + shift,
                        style,
                        color=colour[name],
                        marker="osv"[j % 3],
                        markersize=4,
                        label=f"{name}: {label}" + (f" (mean of {n} seeds)" if n > 1 else ""),
                    )
                    if n > 1:
                        ax.fill_between(
                            curve["steps"],
                            np.asarray(low[key], dtype=float) + shift,
                            np.asarray(high[key], dtype=float) + shift,
                            color=colour[name],
                            alpha=0.12,
                        )
        ax.set_xlabel("training steps")
        ax.set_ylabel("fraction of learning-curve episodes\n(runs offset by 0.015)")
        ax.set_ylim(-0.04, 1.06)
        ax.set_title(title_ + ("\nbands: min-max over training seeds" if _seeded(read) else ""))
        if ax.lines:  # beside the axes: inside, the legend would hide the curves at 0 and 1
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))

    for name, (curve, low, high, n) in read.items():
        if curve.get("steps") and "accepting_visits" in curve:
            ax_acc.plot(
                curve["steps"],
                curve["accepting_visits"],
                "-o",
                color=colour[name],
                markersize=3,
                label=f"{name} (learning curve" + (f", mean of {n} seeds)" if n > 1 else ")"),
            )
            if n > 1:
                ax_acc.fill_between(
                    curve["steps"],
                    low["accepting_visits"],
                    high["accepting_visits"],
                    color=colour[name],
                    alpha=0.12,
                )
    for name in names:
        if name in read:
            continue
        v = policies[name].get("accepting_visits")
        if v is not None and np.isfinite(v):
            ax_acc.axhline(v, color=colour[name], lw=1.2, ls="--", label=f"{name} (evaluation)")
    ax_acc.set_xlabel("training steps")
    ax_acc.set_ylabel("accepting automaton visits per episode")
    ax_acc.set_title("task progress")
    if ax_acc.lines:
        ax_acc.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    out = Path(path)
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return out
