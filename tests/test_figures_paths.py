"""Figure-2-style trajectories (``plan --plot``, ``--compare-with``, the demo's PNG): content."""

from __future__ import annotations

import json

import matplotlib
import numpy as np
import pytest
from PIL import Image

from secmarl.abstraction import build_wts
from secmarl.cli import main
from secmarl.plan import plan
from secmarl.plots.partition import draw_partition, figure_of
from secmarl.plots.paths import PathSet, crossings, locate_path, trajectories_figure
from secmarl.scenario import load_scenario
from secmarl.trajectory import plan_trajectory

matplotlib.use("Agg")


def _texts(fig) -> list[str]:
    out = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    return [t for t in out if t]


def _legend_labels(ax) -> list[str]:
    leg = ax.get_legend()
    return [] if leg is None else [t.get_text() for t in leg.get_texts()]


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    p = plan(sc, wts=wts)
    tr = plan_trajectory(p, wts)
    return sc, p, tr


def test_partition_draws_propositions_observations_and_per_agent_starts():
    sc = load_scenario("warehouse_3drones")
    fig = figure_of(sc)
    texts = _texts(fig)
    for r in sc.regions:  # every region's name and each of its propositions is drawn
        assert any(t.startswith(r.name) for t in texts)
        for lab in r.labels:
            assert any(lab in t for t in texts), lab
    labels = _legend_labels(fig.axes[0])
    symbols = {r.observation for r in sc.regions}
    assert {f"observation {s}" for s in symbols} <= set(labels)
    assert "obstacle (obs)" in labels
    # per agent: only that agent's own start is marked
    from matplotlib.figure import Figure

    for i, a in enumerate(sc.agents):
        ax = Figure().add_subplot()
        draw_partition(ax, sc, agent=i, legend=False)
        starts = [ln for ln in ax.get_lines() if ln.get_marker() == "s"]
        assert len(starts) == 1 and len(starts[0].get_xdata()) == len(set(a.initial))
        pts = np.column_stack([starts[0].get_xdata(), starts[0].get_ydata()])
        marked = {sc.regions[k].name for k in locate_path(sc, pts)}
        assert marked == set(a.initial)


def test_crossings_against_direct_membership(case):
    sc, _, tr = case
    for i in range(tr.x.shape[1]):
        x = tr.x[:, i]
        r = locate_path(sc, x)
        for c in crossings(sc, x):  # oracle: the polytopes contain the samples either side
            assert sc.regions[c.source].polytope.contains(x[c.sample - 1 : c.sample], 1e-9).all()
            assert sc.regions[c.target].polytope.contains(x[c.sample : c.sample + 1], 1e-9).all()
        assert len(crossings(sc, x)) == int(np.sum(r[1:] != r[:-1]))


def test_trajectories_figure_marks_moves_waits_lap_and_the_copy_in_the_obstacle(case):
    sc, p, tr = case
    period = float(tr.t[-1] - tr.t[tr.loop] + tr.t[1])
    fig = trajectories_figure(sc, PathSet("optimum", tr.t, tr.x, tr.copy_x, tr.loop, period))
    assert len(fig.axes) == len(sc.agents)
    obstacle = [k for k, r in enumerate(sc.regions) if "obs" in r.labels]
    for i, ax in enumerate(fig.axes):
        labels = _legend_labels(ax)
        name = sc.agents[i].name
        assert f"{name} real" in labels and f"{name} copy" in labels
        assert "start (t = 0)" in labels and "suffix lap starts (repeats forever)" in labels
        # one arrowhead per crossing of the real and of the copy path
        n_arrows = sum(
            1 for a in ax.texts if a.get_text() == "" and getattr(a, "arrow_patch", None)
        )
        n_cross = len(crossings(sc, tr.x[:, i])) + len(crossings(sc, tr.copy_x[:, i]))
        assert n_arrows == n_cross
        copy_regions = set(locate_path(sc, tr.copy_x[:, i]))
        in_obstacle = any(k in copy_regions for k in obstacle)
        assert in_obstacle == any("copy in the obstacle" in lab for lab in labels)
        # a copy waiting a whole step somewhere gets a marker
        steps = [q[i] for q in p.copy_prefix + p.copy_suffix]
        nxt = steps[1:] + steps[len(p.copy_prefix) :][:1]
        waits = any(a == b for a, b in zip(steps, nxt, strict=True))
        if waits:
            assert "copy waits (self-loop)" in labels
    # every real move's switching time is written next to it
    times = " ".join(_texts(fig))
    assert f"s + {period:.3g}k" in times


def test_plan_plot_has_cost_security_region_legend_and_the_shared_palette(
    tmp_path, case, capsys, monkeypatch
):
    from matplotlib.colors import to_hex

    import secmarl.plots.partition as plotting
    from secmarl.plots import style

    sc, p, _ = case
    out = tmp_path / "plan.png"
    assert main(["plan", "two_drones", "--plot", str(out)]) == 0
    with Image.open(out) as im:
        assert im.size[0] >= 1000 and im.size[1] >= 800
    seen = {}
    monkeypatch.setattr(plotting, "save_figure", lambda fig, path, dpi=120: seen.update(fig=fig))
    assert main(["plan", "two_drones", "--plot", str(out)]) == 0
    capsys.readouterr()
    fig = seen["fig"]
    title = fig.get_suptitle()
    assert f"security {p.security}" in title and f"J = {p.cost:.4g}" in title
    for i, ax in enumerate(fig.axes):
        labels = _legend_labels(ax)
        name = sc.agents[i].name
        assert {"observation y1", "observation y2", f"secret of {name}", "obstacle (obs)"} <= set(
            labels
        )
        real = [
            ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2
        ]
        assert real and to_hex(real[0].get_color()) == to_hex(style.agent_colour(i))


def test_compare_with_draws_both_plans_and_their_costs(tmp_path, capsys, monkeypatch):
    import secmarl.plots.partition as plotting

    seen = {}

    def keep(fig, path, dpi=120):
        seen["fig"] = fig
        fig.savefig(path, dpi=40)

    monkeypatch.setattr(plotting, "save_figure", keep)
    out = tmp_path / "cmp.png"
    paper = "tests/data/paper_plan.json"
    assert main(["plan", "two_drones", "--plot", str(out), "--compare-with", paper]) == 0
    capsys.readouterr()
    assert main(["plan", "two_drones", "--evaluate", paper, "--json"]) == 0
    cost = json.loads(capsys.readouterr().out)["cost"]
    fig = seen["fig"]
    titles = [ax.get_title() for ax in fig.axes]
    assert len(fig.axes) == 2 * 2
    assert sum(f"J = {cost:.4g}" in t for t in titles) == 2  # the paper's column, per drone
    assert sum("optimum" in t for t in titles) == 2
    assert f"{cost:.4g}" in fig.get_suptitle()


def test_compare_with_needs_plot_and_a_valid_run(tmp_path, capsys):
    assert main(["plan", "two_drones", "--compare-with", "tests/data/paper_plan.json"]) == 2
    assert "--plot" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"prefix": [["q4", "q4"]], "suffix": [["q3", "q3"]]}))
    code = main(
        ["plan", "two_drones", "--plot", str(tmp_path / "x.png"), "--compare-with", str(bad)]
    )
    assert code == 2
    assert "bad.json" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
