"""``secmarl verify ROLLOUT --plot F``: the verdict and the first failing step, on the map."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.cli import main
from secmarl.plan import plan
from secmarl.plots.paths import locate_path
from secmarl.plots.rollout import failures, ltl_dead_step, rollout_figure
from secmarl.scenario import load_scenario
from secmarl.trajectory import plan_trajectory
from secmarl.verify import verify, write_rollout

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def sc():
    return load_scenario("two_drones")


def _log(path, x, loop=None, u=None):
    t = np.arange(len(x)) * 0.1
    write_rollout(
        path, scenario="two_drones", agents=["drone_1", "drone_2"], dt=0.1, t=t, x=x, u=u, loop=loop
    )
    return path


def _stars(ax):
    return [ln for ln in ax.get_lines() if ln.get_marker() == "*"]


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_type_b_failure_is_starred_on_the_failing_agent_in_its_secret_region(sc, tmp_path):
    wts = build_wts(sc)
    p = plan(sc, security="none", wts=wts)  # the insecure optimum
    tr = plan_trajectory(p, wts)
    path = _log(tmp_path / "b.jsonl", tr.x, tr.loop, tr.u)
    v = verify(path, sc, security="AB")
    assert v.type_b.verdict == "insecure"
    fig = rollout_figure(path, sc, v)
    agent = [a.name for a in sc.agents].index(v.type_b.agent)
    for i, ax in enumerate(fig.axes):
        stars = _stars(ax)
        assert (len(stars) == 1) == (i == agent)
    (x0,), (y0,) = _stars(fig.axes[agent])[0].get_data()
    # oracle: the starred point is in the verdict's secret region (or on its facet)
    region = sc.regions[sc.region_index(v.type_b.region)].polytope
    assert region.contains(np.array([[x0, y0]]), 1e-6).all()
    assert any("Type-B fails first here" in t for t in _legend(fig.axes[agent]))
    assert "FAIL" in fig.get_suptitle() and f"{v.type_b.agent} @ step" in fig.get_suptitle()


def test_ltl_safety_failure_found_by_direct_automaton_run(sc, tmp_path):
    s = np.linspace(0, 1, 61)[:, None]
    x = np.stack([np.hstack([1.5 + 7 * s, 0 * s + 1]), np.hstack([0 * s + 1.5, 1 + 0.2 * s])], 1)
    path = _log(tmp_path / "obs.jsonl", x)
    v = verify(path, sc)
    assert v.ltl.verdict == "violated"
    step = ltl_dead_step(sc, v.path)
    # oracle: the step is the first one whose global state has an agent in the obstacle
    first_obs = next(j for j, q in enumerate(v.path) if "q5" in q)
    assert step == first_obs
    (f,) = [f for f in failures(sc, v) if f.requirement == "LTL"]
    assert f.step == step and f.agent is None
    fig = rollout_figure(path, sc, v)
    assert all(len(_stars(ax)) == 1 for ax in fig.axes)
    (x0,), (y0,) = _stars(fig.axes[0])[0].get_data()
    assert sc.regions[int(locate_path(sc, np.array([[x0 + 1e-3, y0]]))[0])].name == "q5"


def test_passed_log_has_verdict_and_no_star_and_the_cli_writes_it(sc, tmp_path, capsys):
    wts = build_wts(sc)
    p = plan(sc, wts=wts)
    tr = plan_trajectory(p, wts)
    path = _log(tmp_path / "ok.jsonl", tr.x, tr.loop, tr.u)
    fig = rollout_figure(path, sc, verify(path, sc))
    assert fig.get_suptitle().startswith("ok.jsonl: OK")
    assert not any(_stars(ax) for ax in fig.axes)
    out = tmp_path / "v.png"
    assert main(["verify", str(path), "--plot", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert main(["verify", str(path), str(path), "--plot", str(out)]) == 2
    assert "--plot" in capsys.readouterr().err
    assert main(["verify", str(path), "--plot", str(tmp_path / "no" / "v.png")]) == 2


def test_discrete_logs_are_verified_then_refused_for_drawing(tmp_path, capsys):
    from secmarl.verify import write_discrete_rollout

    path = tmp_path / "d.jsonl"
    write_discrete_rollout(
        path, scenario="example1", agents=["agent1", "agent2"], states=[["D", "E"]], loop=None
    )
    assert main(["verify", str(path), "--plot", str(tmp_path / "d.png")]) == 2
    cap = capsys.readouterr()
    assert "d.jsonl" in cap.out and "geometric" in cap.err  # the verdict table is still printed
    assert not (tmp_path / "d.png").exists()
