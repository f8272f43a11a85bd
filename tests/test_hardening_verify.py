"""Hostile rollouts (issue 11): bounded reading, clean errors, no lost verdict in a batch.

On the old code the 400-digit integers, the deep JSON and the npz whose header declares
``(10**12,)`` raised tracebacks (OverflowError, RecursionError, MemoryError), the gzip bomb
was inflated whole, a batch lost every verdict when one log raised, and a scenario name was
resolved against the working folder.
"""

from __future__ import annotations

import gzip
import hashlib
import io
import json
import zipfile

import numpy as np
import pytest

from secmarl.cli import main
from secmarl.errors import RolloutError
from secmarl.scenario import packaged_path
from secmarl.verify import read_rollout, verify, write_discrete_rollout

BIG = "9" * 400
HEAD = {"format": "secmarl.rollout/1", "scenario": "example1", "agents": ["agent1", "agent2"]}


def _good(path):
    write_discrete_rollout(
        path,
        scenario="example1",
        agents=["agent1", "agent2"],
        states=[["D", "E"], ["C", "D"]],
        loop=None,
    )
    return path


def _jsonl(path, header, *records):
    lines = [header if isinstance(header, str) else json.dumps(header)]
    lines += [r if isinstance(r, str) else json.dumps(r) for r in records]
    path.write_text("\n".join(lines) + "\n")
    return path


def _npz_declaring(path, shape):
    """An npz whose ``t`` member's header declares ``shape`` but stores 16 bytes."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": "<f8", "fortran_order": False, "shape": shape}
    )
    header = io.BytesIO()
    np.save(header, np.array(json.dumps({**HEAD, "dt": 0.1})))
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("header.npy", header.getvalue())
        zf.writestr("t.npy", buf.getvalue() + b"\0" * 16)
        zf.writestr("x.npy", buf.getvalue() + b"\0" * 16)
    return path


def _bad_files(d):
    """One log of each bad kind -> (path, words expected in the message)."""
    cont = {**HEAD, "dt": 0.1}
    rec = {"t": 0.0, "x": [[0.0, 0.0], [0.0, 0.0]]}
    return {
        "int_t": (_jsonl(d / "int_t.jsonl", cont, f'{{"t": {BIG}, "x": [[0, 0], [0, 0]]}}'), "t"),
        "int_x": (_jsonl(d / "int_x.jsonl", cont, f'{{"t": 0, "x": [[{BIG}, 0], [0, 0]]}}'), "x"),
        "int_dt": (
            _jsonl(d / "int_dt.jsonl", f'{json.dumps(HEAD)[:-1]}, "dt": {BIG}}}', rec),
            "dt",
        ),
        "digits": (_jsonl(d / "digits.jsonl", cont, '{"t": ' + "9" * 5000 + "}"), "4300"),
        "deep": (
            _jsonl(d / "deep.jsonl", cont, '{"t": 0, "x": ' + "[" * 5000 + "]" * 5000 + "}"),
            "deep",
        ),
        "deep_header": (_jsonl(d / "deep_header.jsonl", "[" * 5000 + "]" * 5000, rec), "deep"),
        "npz_bomb": (_npz_declaring(d / "bomb.npz", (10**12,)), "declares shape"),
        "int_loop": (
            _jsonl(d / "int_loop.jsonl", f'{json.dumps(HEAD)[:-1]}, "loop": {BIG}}}', rec),
            "loop",
        ),
    }


def test_each_bad_kind_is_a_clean_error(tmp_path, capsys):
    for name, (path, words) in _bad_files(tmp_path).items():
        with pytest.raises(RolloutError) as info:
            read_rollout(path)
        msg = str(info.value)
        assert str(path) in msg and words in msg, (name, msg)
        assert len(msg) < 400, (name, "a 400-digit integer must not be echoed whole")


def test_gzip_bomb_is_refused_with_the_numbers(tmp_path, monkeypatch):
    import secmarl.verify.rollout as ro

    monkeypatch.setattr(ro, "MAX_TEXT_BYTES", 1 << 20)
    member = gzip.compress(b"\0" * (1 << 19))
    path = tmp_path / "bomb.jsonl.gz"
    path.write_bytes(member * 8)  # 4 MiB once inflated, 1 MiB allowed
    with pytest.raises(RolloutError, match=r"expands to more than 1048576 bytes"):
        read_rollout(path)
    small = tmp_path / "ok.jsonl.gz"  # under the cap: still read
    _good(tmp_path / "plain.jsonl")
    small.write_bytes(gzip.compress((tmp_path / "plain.jsonl").read_bytes()))
    assert read_rollout(small).n_records == 2


def test_npz_declared_sizes_are_checked_before_allocation(tmp_path, monkeypatch):
    import secmarl.verify.rollout as ro

    with pytest.raises(RolloutError, match=r"declares shape \(1000000000000,\)"):
        read_rollout(_npz_declaring(tmp_path / "a.npz", (10**12,)))
    monkeypatch.setattr(ro, "MAX_NPZ_BYTES", 8)
    with pytest.raises(RolloutError, match="above the limit of 8"):
        read_rollout(_npz_declaring(tmp_path / "b.npz", (2,)))


@pytest.fixture
def fork_workers():
    """Worker processes forked from this one, so that they inherit the test's monkeypatches.

    ``import torchrl`` (another test of the same xdist worker, extra ``marl``) sets the global
    start method to "spawn", whose workers import the unpatched modules afresh.
    """
    import multiprocessing as mp

    old = mp.get_start_method(allow_none=True)
    mp.set_start_method("fork", force=True)
    yield
    mp.set_start_method(old, force=True)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_batch_reports_every_good_verdict(tmp_path, capsys, monkeypatch, jobs, fork_workers):
    import secmarl.verify as sv
    import secmarl.verify.rollout as ro

    monkeypatch.setattr(ro, "MAX_TEXT_BYTES", 1 << 20)  # fork start method: workers inherit it
    good = _good(tmp_path / "good.jsonl")
    bad = [str(p) for p, _ in _bad_files(tmp_path).values()]
    (tmp_path / "bomb.jsonl.gz").write_bytes(gzip.compress(b"\0" * (1 << 19)) * 8)
    bad.append(str(tmp_path / "bomb.jsonl.gz"))
    crash = _good(tmp_path / "crash.jsonl")  # an unexpected error inside the verifier
    real = sv.verify

    def flaky(path, *a, **k):
        if str(path).endswith("crash.jsonl"):
            raise ZeroDivisionError("simulated bug")
        return real(path, *a, **k)

    monkeypatch.setattr(sv, "verify", flaky)
    files = [str(good), *bad, str(crash), str(good)]
    code = main(["verify", *files, "--json", "--jobs", jobs])
    out, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in err
    objects = json.loads(out)
    assert [o["rollout"] for o in objects] == files
    assert objects[0]["ok"] and objects[-1]["ok"]
    assert all("error" in o for o in objects[1:-1])
    assert "unexpected error" in objects[-2]["error"]["message"]
    assert "ZeroDivisionError" in objects[-2]["error"]["message"]
    assert err.count("secmarl verify: error:") == len(files) - 2


def test_packaged_name_is_not_resolved_against_the_working_folder(tmp_path, monkeypatch):
    logs, work = tmp_path / "logs", tmp_path / "work"
    logs.mkdir()
    work.mkdir()
    log = _good(logs / "run.jsonl")
    packaged = packaged_path("example1")
    # a relabelled copy in the working folder, named exactly like the header's reference
    # (the task then names a label no region has: opt in, so the copy is a valid scenario)
    text = packaged.read_text().replace('labels = ["base"]', 'labels = ["other"]')
    text = text.replace("[task]\n", "[task]\nallow_unknown = true\n", 1)
    (work / "example1").write_text(text)
    (work / "example1.toml").write_text(text)
    monkeypatch.chdir(work)
    v = verify(log)
    assert v.scenario_file == str(packaged.resolve())
    assert v.scenario_sha256 == hashlib.sha256(packaged.read_bytes()).hexdigest()
    d = v.to_dict()
    assert d["scenario"] == "example1" and d["scenario_file"] == str(packaged.resolve())
    # a file next to the log wins over the packaged name, and the verdict says which
    (logs / "example1").write_text(text)
    v2 = verify(log)
    assert v2.scenario_file == str((logs / "example1").resolve())
    assert v2.scenario_sha256 == hashlib.sha256(text.encode()).hexdigest()


def test_a_worker_that_dies_costs_only_its_own_log(tmp_path, capsys, monkeypatch, fork_workers):
    import os

    import secmarl.verify as sv

    good = [str(_good(tmp_path / f"good{k}.jsonl")) for k in range(3)]
    killer = str(_good(tmp_path / "killer.jsonl"))
    real = sv.verify

    def dies(path, *a, **k):
        if str(path).endswith("killer.jsonl"):
            os._exit(9)  # as if killed for memory
        return real(path, *a, **k)

    monkeypatch.setattr(sv, "verify", dies)
    files = [good[0], killer, good[1], good[2]]
    code = main(["verify", *files, "--json", "--jobs", "2"])
    out, err = capsys.readouterr()
    objects = json.loads(out)
    assert code == 2 and "Traceback" not in err
    assert [o["rollout"] for o in objects] == files
    assert [o["ok"] for o in objects] == [True, False, True, True]
    assert "BrokenProcessPool" in objects[1]["error"]["message"]


def test_out_of_memory_is_named_not_reported_as_a_bug(tmp_path, capsys, monkeypatch):
    import secmarl.verify as sv

    good = _good(tmp_path / "good.jsonl")

    def exhausted(path, *a, **k):
        raise MemoryError

    monkeypatch.setattr(sv, "verify", exhausted)
    code = main(["verify", str(good), "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in err
    entry = json.loads(out)  # one log: one object, not a list
    message = entry["error"]["message"]
    assert entry["error"]["type"] == "MemoryError"
    assert "out of memory" in message and "please report" not in message
