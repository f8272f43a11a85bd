"""Scenario loading: packaged names, defaults, per-agent overrides, the CLI documents."""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.cli import main
from secmarl.geometry import partition_of
from secmarl.scenario import load_scenario, loads_scenario, packaged_scenarios
from secmarl.scenario.generate import cell_name, grid_scenario, grid_scenario_text

ABSTRACT = """
format = "secmarl.scenario/1"
[[regions]]
name = "a"
observation = "o1"
labels = ["home"]
[[regions]]
name = "b"
observation = "o1"
secret = true
[[regions]]
name = "c"
observation = "o2"
[[transitions]]
from = "a"
to = ["b", "a"]
[[transitions]]
from = "b"
to = ["a"]
weight = 2.5
[[agents]]
name = "x"
initial = ["a"]
[[agents]]
name = "y"
initial = ["c", "a"]
secret = ["c"]
observation = { c = "o1" }
[[agents.transitions]]
from = "c"
to = ["c", "a"]
weight = 0.25
[[agents.transitions]]
from = "a"
to = ["c"]
[task]
ltl = "G F home"
"""


def test_packaged_scenarios_load_and_validate():
    names = packaged_scenarios()
    assert {"example1", "two_drones", "warehouse_3drones"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name and sc.path is not None and sc.path.is_file()
        assert load_scenario(sc.path).region_names == sc.region_names
    big = load_scenario("warehouse_3drones")
    assert len(big.agents) >= 3 and len(big.regions) >= 15


def test_abstract_defaults_and_overrides():
    sc = loads_scenario(ABSTRACT)
    assert sc.kind == "abstract" and sc.task.security == "none" and sc.task.beta == 0.5
    wx, wy = build_wts(sc)
    a, b, c = (wx.index(q) for q in "abc")
    assert wx.weight(a, b) == 1.0 and wx.weight(b, a) == 2.5  # default weight 1.0
    assert not wx.has_transition(a, c)
    assert wx.secret == (False, True, False) and wx.observations == ("o1", "o1", "o2")
    # agent y: own transitions, own secret set, own observation of c
    assert wy.has_transition(a, c) and not wy.has_transition(a, b)
    assert wy.weight(c, c) == 0.25
    assert wy.secret == (False, False, True) and wy.observations == ("o1", "o1", "o1")
    assert wy.initial == (a, c)
    assert wx.labels[a] == frozenset({"home"})


def test_show_json_document(capsys):
    assert main(["scenario", "show", "two_drones", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "secmarl.abstraction/1"
    assert set(doc) == {"format", "regions", "agents"}
    sc = load_scenario("two_drones")
    part = partition_of(sc)
    assert [r["name"] for r in doc["regions"]] == list(sc.region_names)
    for r, poly in zip(doc["regions"], part.regions, strict=True):
        assert set(r) == {"name", "labels", "observation", "secret", "centroid"}
        assert np.allclose(r["centroid"], poly.centroid)
    agent = doc["agents"][0]
    assert set(agent) == {"name", "initial", "secret", "observation", "transitions"}
    assert agent["initial"] == ["q4"] and agent["secret"] == ["q1", "q3"]
    assert agent["observation"]["q1"] == agent["observation"]["q4"] == "y1"
    # candidates: every self-loop and every ordered adjacent pair, exactly once
    pairs = {(t["from"], t["to"]) for t in agent["transitions"]}
    names = sc.region_names
    expected = (
        {(q, q) for q in names}
        | {(names[i], names[j]) for i, j in part.adjacency}
        | {(names[j], names[i]) for i, j in part.adjacency}
    )
    assert pairs == expected and len(agent["transitions"]) == len(expected)
    for t in agent["transitions"]:
        assert set(t) == {"from", "to", "feasible", "weight", "reason"}
        assert (t["weight"] > 0 and t["reason"] is None) if t["feasible"] else t["reason"]


def test_show_json_reports_removed_transitions(tmp_path, capsys):
    text = grid_scenario_text(1, 2, 1).replace("u_min = [-3.0, -3.0]", "u_min = [-0.1, -0.1]")
    text = text.replace("u_max = [3.0, 3.0]", "u_max = [0.1, 0.1]")
    path = tmp_path / "slow.toml"
    path.write_text(text)
    assert main(["scenario", "show", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    moves = [t for t in doc["agents"][0]["transitions"] if t["from"] != t["to"]]
    assert moves and all(
        not t["feasible"] and "infeasible" in t["reason"] and t["weight"] is None for t in moves
    )


def test_show_text_and_plot(tmp_path, capsys):
    out = tmp_path / "p.png"
    assert main(["scenario", "show", "two_drones", "--plot", str(out)]) == 0
    text = capsys.readouterr().out
    assert "adjacency" in text and "q4 -> q6" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left behind
    assert main(["scenario", "show", "example1", "--plot", str(tmp_path / "e.png")]) == 0
    assert main(["scenario", "show", "two_drones", "--plot", "/nonexistent/x.png"]) == 2
    assert main(["scenario", "show", "two_drones", "--plot", str(tmp_path / "x.xyz")]) == 2
    assert "unsupported image type" in capsys.readouterr().err


@pytest.mark.parametrize("rows,cols,agents", [(5, 5, 3), (4, 4, 4), (2, 3, 1)])
def test_grid_generator(rows, cols, agents):
    sc = grid_scenario(rows, cols, agents, seed=2)
    assert len(sc.regions) == rows * cols and len(sc.agents) == agents
    part = partition_of(sc)
    assert part.issues() == []
    for r in sc.regions:
        if r.secret:  # a Type-A copy needs a non-secret region with the same observation
            assert any(o.observation == r.observation and not o.secret for o in sc.regions)
    goals = [r for r in sc.regions if "goal" in r.labels]
    assert len(goals) == agents and not any(g.secret for g in goals)
    assert sc.task.ltl == " & ".join(f"G F goal_{k + 1}" for k in range(agents))
    i, j = sc.region_index(cell_name(0, 0)), sc.region_index(cell_name(0, 1))
    assert part.adjacent(i, j)


def test_scenarios_pickle_and_are_read_only():
    import pickle

    sc = load_scenario("two_drones")
    back = pickle.loads(pickle.dumps(sc))
    assert back.region_names == sc.region_names
    assert dict(back.agents[0].observation) == dict(sc.agents[0].observation)
    assert np.array_equal(back.regions[0].polytope.A, sc.regions[0].polytope.A)
    with pytest.raises((TypeError, AttributeError)):
        sc.agents[0].observation["q1"] = "y9"
    with pytest.raises(ValueError):
        sc.agents[0].A[0, 0] = 5.0
    wts = pickle.loads(pickle.dumps(build_wts(sc)))
    assert len(wts) == 2 and wts[0].transitions
