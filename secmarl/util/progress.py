"""Progress of long work on stderr: a redrawn line on a terminal, plain periodic lines otherwise.

Every command that can run longer than a few seconds (``secmarl rl train``, ``rl eval``,
``rl compare``, ``rl intruder``) reports its progress through :class:`Progress`:

* **on a terminal** (the stream's ``isatty()``) one line is redrawn in place, at most every
  ``redraw`` seconds: ``label [#######.............]  35% 7/20 episodes, 12 s, ETA 22 s``;
* **otherwise** (a log file, a pipe, CI) a plain line is written when the work starts, then at
  most every ``interval`` seconds, and when it ends, so a log shows the work advancing without
  thousands of carriage returns: ``label: 35% (7/20 episodes), 12 s, ETA 22 s``;
* ``enabled=False`` (the commands' ``--no-progress``) writes nothing.

The ETA is the elapsed time per unit done times the units left (a plain linear estimate).  The
helper needs nothing beyond the standard library, so it works without the ``rl`` extra; training
with stable-baselines3 feeds it from a callback (:mod:`secmarl.rl.train`).

Examples
--------
>>> import io
>>> out = io.StringIO()  # not a terminal: plain lines
>>> t = iter([0.0, 4.0, 8.0])
>>> bar = Progress("eval", 4, unit="episodes", stream=out, clock=lambda: next(t))
>>> bar.update(0); bar.update(2); bar.update(4); bar.close()
>>> print(out.getvalue(), end="")
eval: 0% (0/4 episodes)
eval: 100% (4/4 episodes), 8 s
>>> format_seconds(75), format_seconds(3725), format_seconds(9.4)
('1 min 15 s', '1 h 02 min', '9 s')
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

__all__ = ["Progress", "format_seconds"]

BAR_WIDTH = 20


def format_seconds(seconds: float) -> str:
    """A short duration: ``9 s``, ``1 min 15 s``, ``1 h 02 min``."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Progress:
    """Progress of ``total`` units of work, reported on ``stream`` (default ``sys.stderr``).

    Parameters
    ----------
    label
        What is being done (``"train ppo seed 0"``).
    total
        The units of work (at least 1).
    unit
        Their name, shown after the count (``"steps"``, ``"episodes"``).
    enabled
        ``False``: report nothing (``--no-progress``).
    stream
        Where to write; its ``isatty()`` picks the terminal or the plain-line mode.
    interval
        Plain-line mode: seconds between two lines (besides the first and the last).
    redraw
        Terminal mode: seconds between two redraws.
    clock
        The time source (seconds); tests pass a fake one.

    Use :meth:`update` (units done so far) or :meth:`advance`, then :meth:`close`; also a context
    manager.  Calling the object as ``bar(done, total=None)`` is :meth:`update` (the
    ``progress(done, total)`` callbacks of the episode loops).
    """

    def __init__(
        self,
        label: str,
        total: int,
        *,
        unit: str = "",
        enabled: bool = True,
        stream: TextIO | None = None,
        interval: float = 15.0,
        redraw: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.label = str(label)
        self.total = max(1, int(total))
        self.unit = unit
        self.enabled = bool(enabled)
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty()) if callable(isatty) else False
        self.interval = float(interval)
        self.redraw = float(redraw)
        self._clock = clock
        self._start: float | None = None
        self._last_write = -math.inf
        self._width = 0  # length of the line drawn last (terminal mode)
        self._emitted: int | None = None  # ``done`` of the last report
        self.done = 0
        self.closed = False

    # -- the public interface ------------------------------------------------------------------
    def update(self, done: int, total: int | None = None) -> None:
        """``done`` units are finished (clamped to ``total``)."""
        if total is not None and int(total) >= 1:
            self.total = int(total)
        self.done = max(0, min(int(done), self.total))
        if not self.enabled or self.closed:
            return
        now = self._clock()
        if self._start is None:
            self._start = now
            self._emit(now)
            return
        if self.done >= self.total:
            self._emit(now)
            return
        wait = self.redraw if self.tty else self.interval
        if now - self._last_write >= wait:
            self._emit(now)

    __call__ = update

    def advance(self, n: int = 1) -> None:
        """``n`` more units are finished."""
        self.update(self.done + n)

    def write(self, message: str) -> None:
        """A line of its own (a stage, a note) without breaking the redrawn line."""
        if not self.enabled:
            return
        if self.tty and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0
        self.stream.write(message + "\n")
        self.stream.flush()
        if self.tty and self._start is not None and not self.closed:
            self._emit(self._clock())

    def close(self) -> None:
        """Report the end (100% when all units were done, else where it stopped)."""
        if self.closed:
            return
        self.closed = True
        if not self.enabled or (not self.tty and self._emitted == self.done):
            return  # plain lines: the last one already says where the work ended
        now = self._clock()
        if self._start is None:
            self._start = now
        self._emit(now, final=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def finish(self) -> None:
        """All units done: :meth:`update` to ``total``, then :meth:`close`."""
        self.update(self.total)
        self.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- formatting ----------------------------------------------------------------------------
    def _times(self, now: float, final: bool) -> str:
        elapsed = now - (self._start if self._start is not None else now)
        if self.done <= 0 or elapsed <= 0:
            return ""
        parts = [format_seconds(elapsed)]
        if self.done < self.total and not final:
            parts.append("ETA " + format_seconds(elapsed / self.done * (self.total - self.done)))
        return ", " + ", ".join(parts)

    def line(self, now: float | None = None, *, final: bool = False) -> str:
        """The text reported at ``now`` (without carriage return or newline)."""
        now = self._clock() if now is None else now
        pct = int(100 * self.done / self.total)
        count = f"{self.done}/{self.total}" + (f" {self.unit}" if self.unit else "")
        times = self._times(now, final)
        if self.tty:
            fill = BAR_WIDTH * self.done // self.total
            bar = "#" * fill + "." * (BAR_WIDTH - fill)
            return f"{self.label} [{bar}] {pct:3d}% {count}{times}"
        return f"{self.label}: {pct}% ({count}){times}"

    def _emit(self, now: float, final: bool = False) -> None:
        text = self.line(now, final=final)
        if self.tty:
            pad = max(0, self._width - len(text))
            self.stream.write("\r" + text + " " * pad)
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self._last_write = now
        self._emitted = self.done
