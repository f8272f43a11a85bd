"""What every benchmark script shares: CPU clocks, peak memory, limited children, progress, verdict.

* :func:`header` - the lines that head a table: the command, the date (UTC), the machine;
* :func:`cpu` - CPU seconds of this process (``time.process_time``: user + system, all
  threads), never wall time: the machine is shared, so wall times move with its load;
* :func:`peak_mb` - peak resident memory of this process (``ru_maxrss``);
* :func:`run_limited` - a function in a spawned child process with ``RLIMIT_AS`` (memory) and
  ``RLIMIT_CPU`` (CPU seconds) set; the child reports its own CPU time and peak memory, and a
  child over a limit comes back as ``{"ok": False, "why": "CPU > 60 s"}`` (or out of memory,
  or crashed), never as a hung benchmark;
* :func:`progress` - a :class:`secmarl.util.progress.Progress` on stderr: a redrawn bar on a
  terminal, one line per case otherwise, nothing with ``--no-progress``
  (:func:`add_progress_flag`);
* :func:`verdict` - the last line of a run: ``verdict: targets met (...)`` or ``verdict:
  targets NOT met (...)``.

Scripts import it as ``from _bench import ...`` (the ``benchmarks/`` folder is on
``sys.path`` when a script in it runs).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import platform
import resource
import signal
import sys
import time
from collections.abc import Callable
from typing import Any

from secmarl.util.progress import Progress

__all__ = [
    "add_progress_flag",
    "cpu",
    "header",
    "machine",
    "peak_mb",
    "progress",
    "run_limited",
    "verdict",
]

OOM_EXIT = 3  # exit code of a child that ran out of memory


def machine() -> str:
    """``x86_64, 2 cores shared, Python 3.11.7``."""
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores shared, "
        f"Python {platform.python_version()}"
    )


def header(script: str, argv: list[str] | None = None, what: str = "CPU seconds") -> str:
    """The command line, the date and the machine of a run, as Markdown lines."""
    args = sys.argv[1:] if argv is None else argv
    cmd = " ".join(["python", script, *args])
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return f"`{cmd}`  \n{when}, {machine()}; {what}"


def cpu() -> float:
    """CPU seconds of this process so far (user + system)."""
    return time.process_time()


def peak_mb(children: bool = False) -> float:
    """Peak resident memory in MB of this process (or of its waited-for children)."""
    who = resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF
    return resource.getrusage(who).ru_maxrss / 1024.0


def add_progress_flag(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: no progress lines on stderr."""
    parser.add_argument(
        "--no-progress", action="store_true", help="do not report progress on stderr"
    )


def progress(label: str, total: int, args: Any = None, unit: str = "cases") -> Progress:
    """Progress of ``total`` cases on stderr: one line per case when stderr is not a terminal."""
    enabled = not getattr(args, "no_progress", False)
    bar = Progress(label, total, unit=unit, enabled=enabled, interval=0.0)
    bar.update(0)  # the clock starts now, and the first line says what is coming
    return bar


def verdict(met: bool | None, detail: str, file: Any = None) -> str:
    """The one-line verdict that ends a run (``None``: no target to judge), on stdout unless
    ``file`` is given (stderr under ``--json``, to keep the JSON parseable)."""
    if met is None:
        line = f"verdict: {detail}"
    else:
        line = f"verdict: targets {'met' if met else 'NOT met'} ({detail})"
    print(line, file=sys.stdout if file is None else file, flush=True)
    return line


def _child(queue, fn, args, memory_gb, cpu_limit) -> None:
    if memory_gb is not None:
        limit = int(memory_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    if cpu_limit is not None:
        sec = int(math.ceil(cpu_limit))
        resource.setrlimit(resource.RLIMIT_CPU, (sec, sec + 5))
    start = time.process_time()
    try:
        result = fn(*args)
    except MemoryError:
        os._exit(OOM_EXIT)  # nothing can be allocated any more, not even the message
    result = dict(result)
    result.setdefault("ok", True)
    result.setdefault("cpu", time.process_time() - start)
    result["child_cpu"] = time.process_time()  # the whole child, imports included
    result["peak_mb"] = peak_mb()
    queue.put(result)


def run_limited(
    fn: Callable[..., dict],
    *args: Any,
    cpu_limit: float | None = 60.0,
    memory_gb: float | None = 4.0,
    wall_factor: float = 10.0,
) -> dict:
    """``fn(*args)`` (a module-level function returning a dict) in a spawned, limited child.

    The result gains ``cpu`` (CPU seconds of the call, unless ``fn`` set it), ``child_cpu``
    and ``peak_mb``; over a limit: ``{"ok": False, "why": ...}``.  The wall-clock guard is
    ``wall_factor`` times the CPU limit (a child stuck waiting).
    """
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(queue, fn, args, memory_gb, cpu_limit))
    proc.start()
    wall = None if cpu_limit is None else wall_factor * cpu_limit + 30.0
    result = None
    deadline = None if wall is None else time.monotonic() + wall
    while result is None:  # read before join: a large result would block the child's exit
        try:
            result = queue.get(timeout=1.0)
        except Exception:  # queue.Empty
            if not proc.is_alive():
                break
            if deadline is not None and time.monotonic() > deadline:
                proc.terminate()
                proc.join()
                return {"ok": False, "why": f"wall > {wall:.0f} s"}
    proc.join()
    if result is not None:
        return result
    if proc.exitcode == OOM_EXIT:
        return {"ok": False, "why": f"out of memory (> {memory_gb:g} GB)"}
    if cpu_limit is not None and proc.exitcode in (-signal.SIGXCPU, -signal.SIGKILL):
        return {"ok": False, "why": f"CPU > {cpu_limit:g} s"}
    return {"ok": False, "why": f"crashed (exit {proc.exitcode})"}
