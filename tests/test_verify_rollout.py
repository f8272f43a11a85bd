"""Rollout formats (JSONL, gzip, npz), atomic writers, bad input and the ``secmarl verify`` CLI."""

from __future__ import annotations

import gzip
import json
import os

import numpy as np
import pytest

from secmarl.cli import main
from secmarl.errors import RolloutError
from secmarl.verify import read_rollout, verify, write_discrete_rollout, write_rollout

AGENTS = ["drone_1", "drone_2"]


@pytest.fixture(scope="module")
def q4():
    from secmarl.geometry import partition_of
    from secmarl.scenario import load_scenario

    sc = load_scenario("two_drones")
    return partition_of(sc).regions[sc.region_index("q4")].centroid


def hover(q4, T=5):
    """Both drones hovering at q4's centroid: a valid (stuttering) run of the abstraction."""
    x = np.broadcast_to(q4, (T, 2, 2)).copy()
    x += np.linspace(0, 0.01, T)[:, None, None]
    return np.arange(T) * 0.1, x


# ----------------------------------------------------------------------------------------------
# formats


@pytest.mark.parametrize("name", ["r.jsonl", "r.jsonl.gz", "r.npz"])
def test_continuous_round_trip(tmp_path, name):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.1, 0.2, 7))
    x, u = rng.normal(size=(7, 2, 2)), rng.normal(size=(7, 2, 2))
    p = tmp_path / name
    write_rollout(
        p,
        scenario="two_drones",
        agents=AGENTS,
        dt=0.1,
        t=t,
        x=x,
        u=u,
        loop=3,
        metadata={"policy": "test", "seed": 1},
    )
    r = read_rollout(p)
    assert r.kind == "continuous" and r.agents == tuple(AGENTS) and r.loop == 3
    np.testing.assert_array_equal(r.t, t)  # exact: floats round-trip through repr
    np.testing.assert_array_equal(r.x, x)
    np.testing.assert_array_equal(r.u, u)
    assert r.header["policy"] == "test" and r.dt == 0.1
    assert [f for f in os.listdir(tmp_path) if f != name] == []  # no temporary files left


@pytest.mark.parametrize("name", ["d.jsonl", "d.gz", "d.npz"])
def test_discrete_round_trip(tmp_path, name):
    p = tmp_path / name
    states = [["q4", "q4"], ["q4", "q6"], ["q4", "q6"]]
    write_discrete_rollout(p, scenario="two_drones", agents=AGENTS, states=states, loop=1)
    r = read_rollout(p)
    assert r.kind == "discrete" and [list(s) for s in r.q] == states and r.loop == 1


def test_gzip_file_is_gzip(tmp_path, q4):
    t, x = hover(q4)
    p = tmp_path / "r.jsonl.gz"
    write_rollout(p, scenario="two_drones", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
    with gzip.open(p, "rt") as fh:
        assert json.loads(fh.readline())["format"] == "secmarl.rollout/1"


def test_failed_write_leaves_old_file_and_no_temp(tmp_path, monkeypatch, q4):
    t, x = hover(q4)
    p = tmp_path / "r.jsonl"
    write_rollout(p, scenario="two_drones", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
    before = p.read_bytes()

    def boom(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        write_rollout(p, scenario="x", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
    assert p.read_bytes() == before
    assert os.listdir(tmp_path) == ["r.jsonl"]
    bad = x.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(RolloutError, match="NaN"):
        write_rollout(
            tmp_path / "n.jsonl", scenario="x", agents=AGENTS, dt=0.1, t=t, x=bad, u=None, loop=None
        )
    assert not (tmp_path / "n.jsonl").exists()


# ----------------------------------------------------------------------------------------------
# bad input: each names the file and the line


HEADER = {
    "format": "secmarl.rollout/1",
    "scenario": "two_drones",
    "agents": AGENTS,
    "dt": 0.1,
    "loop": None,
}


def lines_file(tmp_path, lines, name="bad.jsonl", newline=True):
    p = tmp_path / name
    p.write_text("\n".join(lines) + ("\n" if newline else ""))
    return p


def rec(t, a=(2.0, 1.0), b=(2.0, 1.0)):
    return json.dumps({"t": t, "x": [list(a), list(b)]})


def cases(q4):
    c = list(map(float, q4))
    h = json.dumps(HEADER)
    good = [rec(0.0, c, c), rec(0.1, c, c), rec(0.2, c, c)]
    return {
        "truncated": ([h, *good, '{"t": 0.3, "x": [[1.0'], 5, "truncated", False),
        "invalid_json": ([h, good[0], "{t: 1}", good[2]], 3, "invalid JSON", True),
        "missing_header": (good, 1, "missing header", True),
        "unknown_version": (
            [json.dumps({**HEADER, "format": "secmarl.rollout/9"}), *good],
            1,
            "version",
            True,
        ),
        "agent_count_record": (
            [h, good[0], json.dumps({"t": 0.1, "x": [c]})],
            3,
            "one vector per agent",
            True,
        ),
        "agent_count_header": (
            [
                json.dumps({**HEADER, "agents": ["a", "b", "c"]}),
                json.dumps({"t": 0.0, "x": [c, c, c]}),
            ],
            1,
            "3 agents in the log",
            True,
        ),
        "dimension": (
            [h, json.dumps({"t": 0.0, "x": [c + [0.0], c + [0.0]]})],
            2,
            "dimension",
            True,
        ),
        "ragged_dimension": (
            [h, good[0], json.dumps({"t": 0.1, "x": [c, c + [1.0]]})],
            3,
            "dimension",
            True,
        ),
        "nan": ([h, good[0], '{"t": 0.1, "x": [[NaN, 1.0], [2.0, 1.0]]}'], 3, "NaN", True),
        "inf": (
            [h, good[0], good[1], '{"t": Infinity, "x": [[2.0, 1.0], [2.0, 1.0]]}'],
            4,
            "NaN or infinite",
            True,
        ),
        "times": ([h, good[0], good[2], good[1]], 4, "times must increase", True),
        "missing_scenario": (
            [json.dumps({k: v for k, v in HEADER.items() if k != "scenario"}), *good],
            1,
            "names no scenario",
            True,
        ),
        "scenario_not_found": (
            [json.dumps({**HEADER, "scenario": "no_such_scenario_xyz"}), *good],
            1,
            "no_such_scenario_xyz",
            True,
        ),
        "unknown_region": (
            [
                json.dumps({**HEADER, "dt": None}),
                json.dumps({"q": ["q4", "q4"]}),
                json.dumps({"q": ["q4", "q99"]}),
            ],
            3,
            "unknown region 'q99'",
            True,
        ),
        "boolean": ([h, good[0], '{"t": 0.1, "x": [[true, 1.0], [2.0, 1.0]]}'], 3, "numbers", True),
        "loop_range": ([json.dumps({**HEADER, "loop": 7}), *good], 1, "loop", True),
        "not_a_run": ([h, rec(0.0, c, c), rec(0.1, (9.0, 4.5), c)], 3, "not a run", True),
    }


CASE_NAMES = [
    "truncated",
    "invalid_json",
    "missing_header",
    "unknown_version",
    "agent_count_record",
    "agent_count_header",
    "dimension",
    "ragged_dimension",
    "nan",
    "inf",
    "times",
    "missing_scenario",
    "scenario_not_found",
    "unknown_region",
    "boolean",
    "loop_range",
    "not_a_run",
]


@pytest.mark.parametrize("case", CASE_NAMES)
def test_bad_input_names_file_and_line(tmp_path, capsys, q4, case):
    lines, line, text, newline = cases(q4)[case]
    p = lines_file(tmp_path, lines, newline=newline)
    with pytest.raises(RolloutError) as e:
        verify(p)
    assert e.value.file == str(p) and e.value.line == line, str(e.value)
    assert text in str(e.value)
    assert main(["verify", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:{line}:" in err and "Traceback" not in err


def test_truncated_gzip_and_npz(tmp_path, q4):
    t, x = hover(q4, 2000)
    for name in ("r.jsonl.gz", "r.npz"):
        p = tmp_path / name
        write_rollout(p, scenario="two_drones", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2])
        with pytest.raises(RolloutError, match="truncated") as e:
            read_rollout(p)
        assert e.value.file == str(p)
        if name.endswith(".gz"):  # the line the stream breaks off in
            assert e.value.line is not None and 1 < e.value.line < 2002


def test_not_utf8_and_not_gzip(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_bytes(b"\xff\xfe\x00garbage\n")
    with pytest.raises(RolloutError, match="UTF-8"):
        read_rollout(p)
    g = tmp_path / "r.jsonl.gz"
    g.write_bytes(b"not gzip at all")
    with pytest.raises(RolloutError, match="corrupt"):
        read_rollout(g)


def test_npz_bad_arrays_name_the_field(tmp_path, q4):
    t, x = hover(q4)
    p = tmp_path / "r.npz"
    header = np.array(json.dumps(HEADER))
    np.savez(p, header=header, t=t, x=x[:, :1])
    with pytest.raises(RolloutError) as e:
        read_rollout(p)
    assert e.value.field == "x"
    x2 = x.copy()
    x2[3, 1, 1] = np.inf
    np.savez(p, header=header, t=t, x=x2)
    with pytest.raises(RolloutError, match="record 3"):
        read_rollout(p)
    np.savez(p, t=t, x=x)
    with pytest.raises(RolloutError, match="header"):
        read_rollout(p)


# ----------------------------------------------------------------------------------------------
# CLI


def test_cli_many_logs_bad_one_still_reports_others(tmp_path, capsys, q4):
    t, x = hover(q4)
    good = tmp_path / "good.npz"
    write_rollout(good, scenario="two_drones", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
    bad = lines_file(tmp_path, [json.dumps(HEADER), "{oops"], newline=True)
    code = main(["verify", str(good), str(bad), "--json", "--security", "B", "--jobs", "2"])
    out = json.loads(capsys.readouterr().out)
    assert code == 2
    assert isinstance(out, list) and len(out) == 2
    assert out[0]["format"] == "secmarl.verdict/1" and out[0]["type_b"]["verdict"] == "secure"
    assert out[0]["type_a"]["verdict"] == "not_checked"
    assert out[0]["path"] == [["q4", "q4"]] and out[0]["semantics"] == "stutter"
    assert out[1]["ok"] is False and out[1]["error"]["line"] == 2
    # a hovering run never scans: the task is violated (exit 1), the table says so
    assert main(["verify", str(good)]) == 1
    table = capsys.readouterr().out
    assert "violated" in table and "FAIL" in table


def test_cli_scenario_relative_to_log_folder(tmp_path, capsys, q4):
    import shutil

    from secmarl.scenario import load_scenario

    src = load_scenario("two_drones").path
    sub = tmp_path / "logs"
    sub.mkdir()
    shutil.copy(src, sub / "mine.toml")
    t, x = hover(q4)
    p = sub / "r.jsonl"
    write_rollout(p, scenario="mine.toml", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
    v = verify(p)
    assert v.scenario == load_scenario(src).name
    # --scenario overrides the header (here: a header naming a missing file)
    write_rollout(p, scenario="missing.toml", agents=AGENTS, dt=0.1, t=t, x=x, u=None, loop=None)
    with pytest.raises(RolloutError, match="missing.toml"):
        verify(p)
    assert main(["verify", str(p), "--scenario", str(sub / "mine.toml"), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["ltl"]["verdict"] == "violated"


def test_discrete_lasso_must_close_into_a_cycle(tmp_path):
    p = tmp_path / "lasso.jsonl"
    states = [["A", "A"], ["B", "B"], ["C", "C"]]  # C -> A is no transition of example1
    write_discrete_rollout(
        p, scenario="example1", agents=["agent1", "agent2"], states=states, loop=0
    )
    with pytest.raises(RolloutError, match="closing the lasso") as e:
        verify(p)
    assert "from record 2 to record 0" in str(e.value) and e.value.file == str(p)
    write_discrete_rollout(
        p, scenario="example1", agents=["agent1", "agent2"], states=states, loop=2
    )  # C -> C closes
    v = verify(p)
    assert v.semantics == "lasso" and v.loop == 2 and [list(s) for s in v.path] == states
