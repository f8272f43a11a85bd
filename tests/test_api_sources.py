"""Every public entry point takes a path, a packaged name or a Scenario; Plan's named views."""

from __future__ import annotations

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.errors import ScenarioError
from secmarl.plan import evaluate, plan
from secmarl.scenario import as_scenario, load_scenario, packaged_scenarios
from secmarl.scenario.generate import grid_scenario_text
from secmarl.trajectory import plan_trajectory


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.toml"
    path.write_text(grid_scenario_text(2, 2, 1, security="none"))
    return path


def test_as_scenario():
    sc = load_scenario("example1")
    assert as_scenario(sc) is sc
    assert as_scenario("example1").region_names == sc.region_names
    with pytest.raises(ScenarioError, match="expected a Scenario.*got int"):
        as_scenario(42)


def test_plan_and_evaluate_accept_name_path_and_scenario(grid):
    sc = load_scenario("example1")
    ref = plan(sc, security="AB")
    for source in ("example1", sc.path, str(sc.path)):
        p = plan(source, security="AB")
        assert (p.cost, p.prefix, p.suffix) == (ref.cost, ref.prefix, ref.suffix)
        ev = evaluate(source, p.prefix, p.suffix, security="AB")
        assert ev.ok and ev.cost == pytest.approx(ref.cost)
    g = load_scenario(grid)
    assert plan(str(grid)).cost == pytest.approx(plan(g).cost)


def test_build_wts_and_trajectory_accept_sources(grid):
    sc = load_scenario(grid)
    wts = build_wts(sc)
    assert build_wts(str(grid))[0].states == wts[0].states
    assert [w.agent for w in build_wts("example1")] == [
        a.name for a in load_scenario("example1").agents
    ]
    p = plan(sc)
    ref = plan_trajectory(p, wts)
    for source in (sc, grid, str(grid)):
        tr = plan_trajectory(p, source)
        np.testing.assert_allclose(tr.x, ref.x)
        assert tr.loop == ref.loop


def test_env_accepts_sources(grid):
    pytest.importorskip("pettingzoo")
    from secmarl.envs.secure_drones_v0 import parallel_env

    for source in (load_scenario(grid), grid, str(grid)):
        env = parallel_env(source)
        obs, _ = env.reset(seed=0)
        assert set(obs) == set(env.agents)


def test_plan_named_views_and_str():
    sc = load_scenario("example1")
    names = sc.region_names
    for security in ("none", "AB"):
        p = plan(sc, security=security)
        assert p.named_prefix == tuple(tuple(names[i] for i in q) for q in p.prefix)
        assert p.named_suffix == tuple(tuple(names[i] for i in q) for q in p.suffix)
        assert all(isinstance(r, str) for q in p.named_suffix for r in q)
        text = str(p)
        assert f"security {security}" in text and f"{p.cost:.6g}" in text
        for q in p.named_suffix:
            assert "(" + ", ".join(q) + ")" in text
        if security == "AB":
            assert p.named_copy_suffix == tuple(tuple(names[i] for i in q) for q in p.copy_suffix)
            assert "copy" in text
        else:
            assert p.named_copy_prefix is None and "copy" not in text


def test_packaged_names_resolve():
    assert {"example1", "two_drones", "warehouse_3drones"} <= set(packaged_scenarios())
