"""Private helpers of :mod:`secmarl.scenario`: error collection, line finding, field readers.

``tomllib`` reports no line numbers for the values it returns, so :class:`_Context` finds the
line of a field (``"regions[2].vertices"``) by scanning the TOML text for the table header and
the key, and collects every problem as a :class:`~secmarl.errors.ScenarioError`.  The readers
(``_string``, ``_number``, ``_matrix``, ``_polytope``, ...) check and coerce one TOML value each;
on a bad value they record the error and raise :class:`_Abort` to stop parsing that field.

Not part of the public API: import from :mod:`secmarl.scenario`.

Examples
--------
>>> ctx = _Context('name = "x"\\n[task]\\nltl = "F a"\\nbeta = 2\\n', "demo.toml")
>>> ctx.line_of("task.beta"), ctx.line_of("task"), ctx.line_of("name")
(4, 2, 1)
>>> _number(ctx, 0.25, "task.beta")
0.25
>>> try:
...     _number(ctx, "x", "task.beta")
... except _Abort:
...     print(ctx.errors[0])
demo.toml:4: task.beta: must be a finite number with |value| <= 1e9, got 'x'
"""

from __future__ import annotations

import bisect
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from secmarl.errors import ScenarioError
from secmarl.geometry import Polytope

__all__: list[str] = []  # private module; the names are used by secmarl.scenario

_LABEL = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_RESERVED = {"U", "R", "W", "M", "V", "xor"}

#: Largest magnitude of any number in a scenario (coordinates, matrices, weights, ...).  Far
#: beyond any physical setting, small enough that products and sums of a few thousand terms
#: stay finite and that Qhull / the QP solver work in their accurate range.
MAX_ABS = 1e9
_MAX_TEXT = "1e9"

#: Smallest extent of a region or the workspace along any axis.  The geometry's tolerances are
#: absolute (1e-7 .. 1e-6: facets, adjacency, point location, the QP's checks), so a smaller
#: region would be judged by tolerances of its own size: adjacencies vanish, the checks pass
#: vacuously, Qhull fails.  Such a scenario is refused; rescale its units instead.
MIN_EXTENT = 1e-3


def _valid_label(label: str) -> bool:
    """Whether ``label`` reads as one proposition in Spot syntax (and in :mod:`secmarl.ltl`).

    Identifiers only; not ``true``/``false`` (any case) nor a binary operator word; and not
    starting with ``F``, ``G`` or ``X`` followed by a non-digit (``Fuel`` reads as ``F uel``).
    """
    if not _LABEL.match(label) or label in _RESERVED or label.lower() in ("true", "false"):
        return False
    return not (label[0] in "FGX" and (len(label) == 1 or not label[1].isdigit()))


# ---------------------------------------------------------------------------------- errors
class _Abort(Exception):
    """Internal: stop parsing one field after its error was recorded."""


class _Context:
    """Collects errors with best-effort line numbers.

    The table headers are indexed on the first lookup (a valid file needs none), by name and
    in line order, so finding a line costs a binary search and a scan of one table: a file of
    10^5 tables with an error in each is reported in linear time.
    """

    def __init__(self, text: str, source: str | None) -> None:
        self.source = source
        self.text = text
        self.errors: list[ScenarioError] = []
        self._seen: set[tuple[str, str]] = set()
        self._lines: list[str] | None = None
        self._index: tuple[list[int], list[str], dict[str, list[int]]] | None = None

    @property
    def lines(self) -> list[str]:
        if self._lines is None:
            self._lines = self.text.splitlines()
        return self._lines

    def _headers(self) -> tuple[list[int], list[str], dict[str, list[int]]]:
        """Header lines in order, their names, and the lines of each name."""
        if self._index is None:
            head = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\-\"]+)\s*\]\]?")
            at: list[int] = []
            names: list[str] = []
            by_name: dict[str, list[int]] = {}
            for k, line in enumerate(self.lines):
                m = head.match(line)
                if m:
                    name = m.group(1).replace('"', "")
                    at.append(k)
                    names.append(name)
                    by_name.setdefault(name, []).append(k)
            self._index = (at, names, by_name)
        return self._index

    def line_of(self, fld: str) -> int | None:
        tokens = [
            (m.group(1), None if m.group(2) is None else int(m.group(2)))
            for m in re.finditer(r"([A-Za-z0-9_\-]+)(?:\[(\d+)\])?", fld)
        ]
        at, names, by_name = self._headers()
        start, stop = 0, len(self.lines)
        table = ""
        rest = tokens
        for depth, (name, idx) in enumerate(tokens):
            full = f"{table}.{name}" if table else name
            lines = by_name.get(full, [])
            lo, hi = bisect.bisect_left(lines, start), bisect.bisect_left(lines, stop)
            if lo == hi:
                break
            pick = lines[lo + idx] if idx is not None and idx < hi - lo else lines[lo]
            start = pick
            # the table ends at the next header that is not one of its sub-tables
            p = bisect.bisect_right(at, pick)
            while p < len(at) and names[p].startswith(full + "."):
                p += 1
            stop = at[p] if p < len(at) else len(self.lines)
            table = full
            rest = tokens[depth + 1 :]
        if not rest:
            return start + 1 if table else None
        key = re.compile(rf"^\s*\"?{re.escape(rest[0][0])}\"?\s*[=.]")
        lo = start + 1 if table else 0
        hi = stop if table else (at[0] if at else len(self.lines))
        for k in range(lo, hi):
            if key.match(self.lines[k]):
                return k + 1
        return start + 1 if table else None

    def error(self, fld: str, message: str) -> None:
        if (fld, message) in self._seen:
            return  # e.g. a shared [dynamics] value checked once per agent: report it once
        self._seen.add((fld, message))
        self.errors.append(
            ScenarioError(message, file=self.source, line=self.line_of(fld), field=fld)
        )

    def fail(self, fld: str, message: str) -> _Abort:
        self.error(fld, message)
        return _Abort()

    def raise_if_any(self) -> None:
        if self.errors:
            first = self.errors[0]
            err = ScenarioError(first.message, file=first.file, line=first.line, field=first.field)
            err.errors = list(self.errors)  # type: ignore[attr-defined]
            raise err


# ---------------------------------------------------------------------------------- fields
def _type_name(v: Any) -> str:
    return {
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        list: "a list",
        dict: "a table",
    }.get(type(v), type(v).__name__)


def _table(ctx: _Context, data: Mapping, key: str, fld: str, allowed: set[str]) -> dict:
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise ctx.fail(fld, f"must be a table, got {_type_name(v)}")
    _unknown(ctx, v, fld, allowed)
    return v


def _unknown(ctx: _Context, table: Mapping, fld: str, allowed: set[str]) -> None:
    for k in table:
        if k not in allowed:
            ctx.error(
                f"{fld}.{k}" if fld else k,
                f"unknown key {k!r} (allowed: {', '.join(sorted(allowed))})",
            )


def _string(ctx: _Context, v: Any, fld: str) -> str:
    if not isinstance(v, str) or not v:
        raise ctx.fail(fld, f"must be a non-empty string, got {_show(v)}")
    return v


def _is_real(v: Any) -> bool:
    """A TOML/JSON number (int or float, not a boolean) inside ``[-MAX_ABS, MAX_ABS]``."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    if isinstance(v, float) and not math.isfinite(v):
        return False
    return -MAX_ABS <= v <= MAX_ABS  # exact for huge ints: no float conversion


def _show(v: Any) -> str:
    """``repr`` of a value for messages, cut short (a 400-digit integer is not echoed)."""
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _g(x: float) -> str:
    """``x`` in short ``g`` notation, the exponent without ``+`` and zeros (``1e6``, ``2.5e-7``)."""
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{x:g}")


def _number(
    ctx: _Context, v: Any, fld: str, lo: float | None = None, hi: float | None = None
) -> float:
    """A real number in ``[-MAX_ABS, MAX_ABS]`` (and ``[lo, hi]`` when given)."""
    if not _is_real(v):
        raise ctx.fail(fld, f"must be a finite number with |value| <= {_MAX_TEXT}, got {_show(v)}")
    x = float(v)
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        if lo is None:
            rule = f"must be <= {_g(hi)}"
        elif hi is None:
            rule = f"must be >= {_g(lo)}"
        else:
            rule = f"must lie in [{_g(lo)}, {_g(hi)}]"
        raise ctx.fail(fld, f"{rule}, got {_show(v)}")
    return x


def _string_list(ctx: _Context, v: Any, fld: str, *, one: bool = False) -> tuple[str, ...]:
    """A list of non-empty strings; a lone string only where the format allows it (``one``)."""
    if isinstance(v, str):
        if not one:
            raise ctx.fail(
                fld,
                f"must be a list of non-empty strings, got a string, {_show(v)} "
                "(write it as a one-element list)",
            )
        v = [v]
    if not isinstance(v, list) or not all(isinstance(s, str) and s for s in v):
        raise ctx.fail(fld, f"must be a list of non-empty strings, got {_show(v)}")
    return tuple(v)


def _text(ctx: _Context, table: Mapping, fld: str) -> None:
    """``description``: free text, so any string (also empty), but only a string."""
    if "description" in table and not isinstance(table["description"], str):
        ctx.error(
            f"{fld}.description" if fld else "description",
            f"must be a string, got {_type_name(table['description'])}",
        )


def _matrix(ctx: _Context, v: Any, fld: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """A numeric array whose shape must match ``shape`` (``None`` = any size)."""
    bad = _bad_leaf(v)
    if bad is not None:
        raise ctx.fail(
            fld,
            f"must be a numeric array of shape {_shape(shape)} with entries |value| <= "
            f"{_MAX_TEXT} (strings and booleans are not numbers), got {_show(bad)}",
        )
    try:
        arr = np.array(v, dtype=float)
    except (ValueError, TypeError):  # ragged
        raise ctx.fail(fld, f"must be a numeric array of shape {_shape(shape)}") from None
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        raise ctx.fail(fld, f"wrong shape {arr.shape}: expected {_shape(shape)}")
    if not np.all(np.isfinite(arr)):
        raise ctx.fail(fld, "contains non-finite numbers")
    arr.setflags(write=False)
    return arr


def _bad_leaf(v: Any) -> Any:
    """The first entry of a nested list that is not a number in range (``None``: all good)."""
    stack = [v]
    while stack:
        item = stack.pop()
        if isinstance(item, list):
            stack.extend(reversed(item))
        elif not _is_real(item):
            return item
    return None


def _shape(shape: tuple[int | None, ...]) -> str:
    return (
        "("
        + ", ".join("k" if s is None else str(s) for s in shape)
        + ("," if len(shape) == 1 else "")
        + ")"
    )


def _polytope(
    ctx: _Context,
    spec: Mapping,
    fld: str,
    dim: int | None,
    kinds: tuple[str, ...] = ("vertices", "halfspaces", "bounds"),
) -> Polytope:
    """``vertices`` (2-D) / ``halfspaces`` / ``bounds`` in ``spec`` -> Polytope.

    ``kinds`` are the geometry keys the table allows (the workspace has no ``vertices``).
    """
    keys = [k for k in kinds if k in spec]
    if len(keys) != 1:
        names = [repr(k) for k in kinds]
        raise ctx.fail(
            fld,
            f"needs exactly one of {', '.join(names[:-1])} or {names[-1]}"
            + (f", got {keys}" if keys else ""),
        )
    key = keys[0]
    sub = f"{fld}.{key}"
    try:
        if key == "vertices":
            V = _matrix(ctx, spec[key], sub, (None, dim if dim is not None else None))
            extent = V.max(axis=0) - V.min(axis=0) if len(V) else V[:0]
            if len(V) > V.shape[1] and np.all(extent > 0):  # else from_vertices names it
                _check_extent(ctx, sub, extent)
            return Polytope.from_vertices(V)
        if key == "bounds":
            B = _matrix(ctx, spec[key], sub, (dim if dim is not None else None, 2))
            if np.all(B[:, 1] > B[:, 0]):  # else from_bounds says "lo < hi"
                _check_extent(ctx, sub, B[:, 1] - B[:, 0])
            return Polytope.from_bounds(B)
        hs = spec[key]
        if not isinstance(hs, dict) or set(hs) != {"A", "b"}:
            raise ctx.fail(sub, "must be a table {A = [[...], ...], b = [...]}")
        A = _matrix(ctx, hs["A"], f"{sub}.A", (None, dim if dim is not None else None))
        b = _matrix(ctx, hs["b"], f"{sub}.b", (A.shape[0],))
        poly = Polytope.from_halfspaces(A, b)
        V = poly.vertices
        _check_extent(ctx, sub, V.max(axis=0) - V.min(axis=0))
        return poly
    except (ValueError, RuntimeError) as err:  # RuntimeError: scipy's QhullError
        raise ctx.fail(sub, str(err).splitlines()[0] if str(err) else type(err).__name__) from None


def _check_extent(ctx: _Context, fld: str, extent: np.ndarray) -> None:
    """Refuse a polytope thinner than :data:`MIN_EXTENT` along an axis (absolute tolerances)."""
    k = int(np.argmin(extent))
    if not extent[k] >= MIN_EXTENT:
        raise ctx.fail(
            fld,
            f"too small: it extends {_g(float(extent[k]))} along axis {k + 1}, below "
            f"{_g(MIN_EXTENT)} (the geometry's tolerances are absolute, about 1e-6); "
            "rescale the units so that every region is at least that wide",
        )


def _get(ctx: _Context, table: Mapping, key: str, fld: str):
    if key not in table:
        raise ctx.fail(fld, "is required")
    return table[key]
