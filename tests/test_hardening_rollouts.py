"""Hostile rollouts, second round (issue 26): argument types, in-memory logs, JSONL lines,
allocation bounds, zip flags and non-regular files.

On the old code ``verify(123 | None | b"path")`` raised ``TypeError`` from deep inside; an
in-memory ``Rollout`` with a ragged ``q`` or a ``t`` shorter than ``x`` raised ``IndexError``,
and one with a decreasing ``t``, ``loop = -1`` or an unknown ``kind`` was verified (wrong
verdicts); a JSONL log with one record split over two lines and two records on another line
verified as ok; a gzip of spaces and a compressed npz declaring 10^8 samples died with
``MemoryError`` ("unexpected error"), as did an npz with the encrypted flag or an unknown
compression method; a FIFO given to ``secmarl verify --scenario`` blocked.
"""

from __future__ import annotations

import dataclasses
import gzip
import io
import json
import os
import signal
import struct
import tracemalloc
import zipfile
from contextlib import contextmanager

import numpy as np
import pytest

import secmarl.verify.rollout as ro_module
from secmarl.cli import main
from secmarl.errors import ArgumentTypeError, InputError, RolloutError, ScenarioError
from secmarl.verify import Rollout, read_rollout, verify, write_discrete_rollout, write_rollout

AGENTS = ["agent1", "agent2"]
HEAD = {"format": "secmarl.rollout/1", "scenario": "example1", "agents": AGENTS}
STATES = [["D", "E"], ["E", "B"], ["D", "E"], ["E", "B"]]


@contextmanager
def _deadline(seconds=20):
    """Fail instead of hanging if a read blocks (a FIFO)."""

    def boom(*_):
        raise TimeoutError("blocked")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _cli(capsys, *argv):
    code = main(["verify", *map(str, argv)])
    err = capsys.readouterr().err
    assert "Traceback" not in err and "unexpected error" not in err, err
    return code, err


@pytest.fixture
def good(tmp_path):
    p = tmp_path / "good.jsonl"
    write_discrete_rollout(p, scenario="example1", agents=AGENTS, states=STATES, loop=None)
    return p


# ----------------------------------------------------------------------------------------------
# verify(): argument types


@pytest.mark.parametrize("arg", [123, None, b"good.jsonl", 1.5, ["a.jsonl"], ""], ids=repr)
def test_verify_rollout_argument_types(arg):
    with pytest.raises(ArgumentTypeError) as e:
        verify(arg)
    assert isinstance(e.value, TypeError) and isinstance(e.value, InputError)
    assert e.value.field == "rollout"


def test_read_rollout_and_scenario_argument_types(good):
    with pytest.raises(ArgumentTypeError) as e:
        read_rollout(b"x.jsonl")
    assert e.value.field == "path" and "bytes" in str(e.value)
    for bad in (123, b"example1", 2.5):
        with pytest.raises(ArgumentTypeError) as e:
            verify(good, bad)
        assert e.value.field == "scenario"


@pytest.mark.parametrize(
    "kw,field",
    [
        ({"semantics": "nope"}, "semantics"),
        ({"semantics": 1}, "semantics"),
        ({"crossing": None}, "crossing"),
        ({"security": "C"}, "security"),
        ({"laps": -1}, "laps"),
        ({"laps": 1.5}, "laps"),
    ],
)
def test_verify_option_values(good, kw, field):
    with pytest.raises(InputError) as e:
        verify(good, **kw)
    assert e.value.field == field


# ----------------------------------------------------------------------------------------------
# in-memory rollouts


def _discrete():
    return read_rollout_like(STATES)


def read_rollout_like(states):
    return Rollout(None, dict(HEAD), "discrete", tuple(AGENTS), None, None, q=tuple(states))


@pytest.fixture(scope="module")
def continuous():
    from secmarl.geometry import partition_of
    from secmarl.scenario import load_scenario

    sc = load_scenario("two_drones")
    q4 = partition_of(sc).regions[sc.region_index("q4")].centroid
    x = np.broadcast_to(q4, (5, 2, 2)).copy() + np.linspace(0, 0.01, 5)[:, None, None]
    head = {"format": "secmarl.rollout/1", "scenario": "two_drones"}
    agents = ("drone_1", "drone_2")
    return Rollout(None, head, "continuous", agents, 0.1, None, t=np.arange(5) * 0.1, x=x)


def test_good_in_memory_rollouts_verify(continuous):
    assert verify(_discrete(), security="AB").type_a.verdict == "secure"
    v = verify(continuous)
    assert v.path and v.ltl.verdict in ("satisfied", "violated")
    listed = dataclasses.replace(continuous, t=continuous.t.tolist(), x=continuous.x.tolist())
    assert verify(listed).path == v.path  # lists are arrays too


DISCRETE_BAD = {
    "ragged_q": ({"q": (("D", "E"), ("E",))}, "q"),
    "long_row": ({"q": (("D", "E", "F"),)}, "q"),
    "q_string": ({"q": "DE"}, "q"),
    "q_numbers": ({"q": ((1, 2),)}, "q"),
    "q_empty": ({"q": ()}, "q"),
    "loop_minus_one": ({"loop": -1}, "loop"),
    "loop_bool": ({"loop": True}, "loop"),
    "loop_past_end": ({"loop": 4}, "loop"),
    "loop_float": ({"loop": 1.0}, "loop"),
    "kind": ({"kind": "hybrid"}, "kind"),
    "agents_dup": ({"agents": ("agent1", "agent1")}, "agents"),
    "agents_str": ({"agents": "agent1"}, "agents"),
    "dt": ({"dt": -0.1}, "dt"),
    "dt_nan": ({"dt": float("nan")}, "dt"),
    "t_on_discrete": ({"t": np.arange(4.0)}, "t"),
    "header": ({"header": ["format"]}, "header"),
    "header_scenario": ({"header": {"scenario": 7}}, "scenario"),
    "lines": ({"lines": np.array([1, 2])}, "lines"),
}


@pytest.mark.parametrize("change,field", DISCRETE_BAD.values(), ids=DISCRETE_BAD.keys())
def test_bad_in_memory_discrete_rollouts(change, field):
    bad = dataclasses.replace(_discrete(), **change)
    with pytest.raises(RolloutError) as e:
        verify(bad, "example1")
    assert e.value.field == field, str(e.value)


def _continuous_bad(c):
    x_ragged = [[[1.0, 1.0], [1.0, 1.0]]] * 4 + [[[1.0, 1.0]]]
    t_down = c.t.copy()
    t_down[3] = 0.05
    x_nan = c.x.copy()
    x_nan[2, 1, 0] = np.nan
    return {
        "t_shorter": ({"t": c.t[:3]}, "t", "3 samples but x has 5"),
        "t_decreasing": ({"t": t_down}, "t", "times must increase"),
        "t_strings": ({"t": np.array(["0", "1", "2", "3", "4"])}, "t", "real numbers"),
        "t_2d": ({"t": c.t[:, None]}, "t", "dimension"),
        "t_missing": ({"t": None}, "t", "missing"),
        "x_ragged": ({"x": x_ragged}, "x", "ragged"),
        "x_agents": ({"x": c.x[:, :1]}, "x", "shape"),
        "x_nan": ({"x": x_nan}, "x", "NaN"),
        "u_shape": ({"u": np.zeros((4, 2, 2))}, "u", "shape"),
        "q_on_continuous": ({"q": (("q4", "q4"),) * 5}, "q", "not q"),
        "no_dt": ({"dt": None}, "dt", "dt"),
        "loop_minus_one": ({"loop": -1}, "loop", "index"),
    }


def test_bad_in_memory_continuous_rollouts(continuous):
    for name, (change, field, words) in _continuous_bad(continuous).items():
        bad = dataclasses.replace(continuous, **change)
        with pytest.raises(RolloutError) as e:
            verify(bad)
        assert e.value.field == field and words in str(e.value), (name, str(e.value))


# ----------------------------------------------------------------------------------------------
# JSON Lines: one record per line


def _lines(path, *lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def test_split_and_joined_records_are_refused_at_their_line(tmp_path, capsys):
    h = json.dumps(HEAD)
    r = [json.dumps({"q": q}) for q in STATES]
    # as many lines as records, and valid JSON once the lines are joined with commas
    split = _lines(
        tmp_path / "split.jsonl", h, r[0], '{"q": ["E", "B"]', '"pad": 1}', r[2] + ", " + r[3]
    )
    joined = _lines(tmp_path / "joined.jsonl", h, r[0], r[1], r[2] + ", " + r[3])
    cases = {split: (3, "invalid JSON"), joined: (4, "Extra data")}
    for path, (line, words) in cases.items():
        with pytest.raises(RolloutError) as e:
            read_rollout(path)
        assert e.value.file == str(path) and e.value.line == line and words in str(e.value)
        code, err = _cli(capsys, path)
        assert code == 2 and f"{path}:{line}:" in err


def test_lines_on_gzip_and_plain_still_read(tmp_path, good):
    gz = tmp_path / "good.jsonl.gz"
    gz.write_bytes(gzip.compress(good.read_bytes()))
    assert read_rollout(gz).q == read_rollout(good).q == tuple(map(tuple, STATES))
    no_newline = tmp_path / "no_newline.jsonl"
    no_newline.write_bytes(good.read_bytes().rstrip(b"\n"))
    assert read_rollout(no_newline).n_records == len(STATES)
    crlf = tmp_path / "crlf.jsonl"
    crlf.write_bytes(good.read_bytes().replace(b"\n", b"\r\n"))
    assert read_rollout(crlf).n_records == len(STATES)


def test_not_utf8_names_the_line(tmp_path):
    p = _lines(tmp_path / "latin1.jsonl", json.dumps(HEAD), '{"q": ["D", "E"]}')
    p.write_bytes(p.read_bytes() + b'{"q": ["\xe9", "E"]}\n')
    with pytest.raises(RolloutError, match="UTF-8") as e:
        read_rollout(p)
    assert e.value.line == 3


# ----------------------------------------------------------------------------------------------
# allocation bounds


def _gzip_of_spaces(path, mib, prefix=b""):
    """A gzip stream of ``mib`` MiB of spaces (~1 KiB compressed per MiB), written in pieces."""
    block = b" " * (1 << 20)
    with gzip.open(path, "wb", compresslevel=1) as fh:
        fh.write(prefix)
        for _ in range(mib):
            fh.write(block)
    return path


def test_gzip_of_spaces_is_refused_without_inflating_it(tmp_path):
    p = _gzip_of_spaces(tmp_path / "spaces.jsonl.gz", 50)
    assert p.stat().st_size < 1 << 20
    tracemalloc.start()
    try:
        with pytest.raises(RolloutError, match="line longer than 16777216 bytes") as e:
            read_rollout(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert e.value.file == str(p) and e.value.line == 1
    assert peak < 48 << 20, peak  # 16 MiB of line, not 50 MiB of text (or 0.9 GiB)


def test_line_limit_is_a_module_constant(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(ro_module, "MAX_LINE_BYTES", 1 << 16)
    prefix = (json.dumps(HEAD) + "\n" + json.dumps({"q": ["D", "E"]}) + "\n").encode()
    p = _gzip_of_spaces(tmp_path / "spaces.jsonl.gz", 1, prefix=prefix)
    with pytest.raises(RolloutError, match="line longer than 65536 bytes") as e:
        read_rollout(p)
    assert e.value.line == 3
    plain = tmp_path / "long.jsonl"
    plain.write_bytes(prefix + b" " * (1 << 17) + b"\n")
    code, err = _cli(capsys, plain)
    assert code == 2 and f"{plain}:3:" in err and "65536" in err


def test_record_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(ro_module, "MAX_RECORDS", 3)
    p = tmp_path / "many.jsonl"
    write_discrete_rollout(p, scenario="example1", agents=AGENTS, states=STATES, loop=None)
    with pytest.raises(RolloutError, match="more than 3 records") as e:
        read_rollout(p)
    assert e.value.line == 5
    n = tmp_path / "many.npz"
    write_discrete_rollout(n, scenario="example1", agents=AGENTS, states=STATES, loop=None)
    with pytest.raises(RolloutError, match="declares 4 records") as e:
        read_rollout(n)
    assert e.value.field == "q"


def test_compressed_npz_declaring_too_many_samples(tmp_path, capsys):
    """10^7 + 1 samples of zeros, deflated (80 MB inflated, 80 KB on disk): refused from the
    member's header under the default limit, before numpy inflates it."""
    T = ro_module.MAX_RECORDS + 1
    p = tmp_path / "zeros.npz"
    header = io.BytesIO()
    np.save(header, np.array(json.dumps({**HEAD, "dt": 0.1})))
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        zf.writestr("header.npy", header.getvalue())
        with zf.open("t.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (T,)}
            )
            block = bytes(8 << 20)
            left = 8 * T
            while left:
                fh.write(block[: min(left, len(block))])
                left -= min(left, len(block))
    assert p.stat().st_size < 4 << 20
    tracemalloc.start()
    try:
        with pytest.raises(RolloutError, match=f"declares {T} records") as e:
            read_rollout(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert e.value.field == "t" and peak < 16 << 20
    code, err = _cli(capsys, p)
    assert code == 2 and "MAX_RECORDS" in err


def _patched_zip(path, *, flag=0, method=None):
    """A valid npz whose members get ``flag`` or-ed into their flags and, if given, the
    compression method ``method``, in the local headers and the central directory."""
    write_rollout(
        path, scenario="two_drones", agents=["drone_1"], dt=0.1, t=np.arange(3.0) * 0.1,
        x=np.ones((3, 1, 2)), u=None, loop=None,
    )  # fmt: skip
    data = bytearray(path.read_bytes())
    for sig, flags_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        at = data.find(sig)
        while at >= 0:
            (bits,) = struct.unpack_from("<H", data, at + flags_at)
            struct.pack_into("<H", data, at + flags_at, bits | flag)
            if method is not None:
                struct.pack_into("<H", data, at + flags_at + 2, method)
            at = data.find(sig, at + 4)
    path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize(
    "kw,words",
    [({"flag": 0x1}, "encrypted"), ({"method": 99}, "unknown zip compression method 99")],
    ids=["encrypted", "method"],
)
def test_npz_flags_and_methods_are_checked(tmp_path, capsys, kw, words):
    p = _patched_zip(tmp_path / "odd.npz", **kw)
    with pytest.raises(RolloutError, match=words) as e:
        read_rollout(p)
    assert e.value.file == str(p) and e.value.field == "header"
    code, err = _cli(capsys, p)
    assert code == 2 and words in err


def test_memory_error_is_bad_input(tmp_path, monkeypatch, good, capsys):
    def oom(*a, **k):
        raise MemoryError

    monkeypatch.setattr(ro_module, "read_jsonl", oom)
    with pytest.raises(RolloutError, match="does not fit in memory") as e:
        read_rollout(good)
    assert e.value.file == str(good)
    code, err = _cli(capsys, good)
    assert code == 2 and "does not fit in memory" in err


# ----------------------------------------------------------------------------------------------
# non-regular files


def test_fifo_and_devices_are_refused_unread(tmp_path, good, capsys):
    fifo = tmp_path / "run.jsonl"
    os.mkfifo(fifo)
    with _deadline():
        for path, kind in ((fifo, "FIFO"), ("/dev/zero", "device"), (tmp_path, "folder")):
            with pytest.raises(RolloutError, match=kind) as e:
                read_rollout(path)
            assert e.value.file == str(path)
        code, err = _cli(capsys, fifo, "/dev/zero")
        assert code == 2 and f"{fifo}: is not a regular file (a FIFO)" in err
        assert "/dev/zero: is not a regular file (a device)" in err
        code, err = _cli(capsys, good, "--scenario", fifo)
        assert code == 2 and "--scenario" in err and str(fifo) in err
        with pytest.raises(ScenarioError, match="not a regular file"):
            verify(good, str(fifo))
        ref = tmp_path / "ref.jsonl"
        ref.write_text(json.dumps({**HEAD, "scenario": str(fifo)}) + '\n{"q": ["D", "E"]}\n')
        with pytest.raises(RolloutError, match="refused before reading") as e:
            verify(ref)
        assert e.value.field == "scenario"
