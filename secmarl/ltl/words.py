"""Lasso words in Spot's syntax: ``a & !b; b; cycle{a; !a}``.

Letters are separated by ``;``; the word must end with ``cycle{...}`` holding at least one
letter.  Each letter is a conjunction of literals (``true``/``1`` for the empty conjunction);
a proposition not mentioned positively is false (closed world), so ``a`` is the letter
``{a}`` and ``!a`` is the empty letter.

Examples
--------
>>> pre, cyc = parse_word("a & b; !a; cycle{b}")
>>> [sorted(x) for x in pre], [sorted(x) for x in cyc]
([['a', 'b'], []], [['b']])
>>> format_word(pre, cyc)
'a & b; 1; cycle{b}'
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from secmarl.errors import LTLSyntaxError
from secmarl.ltl.automaton import Letter
from secmarl.ltl.formula import Formula, needs_quotes
from secmarl.ltl.parser import parse

__all__ = ["parse_word", "format_word"]


def _letter(text: str, start: int, end: int, field: str | None) -> Letter:
    chunk = text[start:end]
    if not chunk.strip():
        raise LTLSyntaxError("empty letter", text, start, field=field)
    try:
        f = parse(" " * start + chunk)  # padding keeps positions absolute
    except LTLSyntaxError as err:
        raise LTLSyntaxError(err.message, text, err.position, field=field) from None
    pos: set[str] = set()
    neg: set[str] = set()

    def walk(g: Formula) -> None:
        if g.op == "and":
            walk(g.args[0])
            walk(g.args[1])
        elif g.op == "ap":
            pos.add(g.name)
        elif g.op == "not" and g.args[0].op == "ap":
            neg.add(g.args[0].name)
        elif g.op != "true":
            offset = len(chunk) - len(chunk.lstrip())
            raise LTLSyntaxError(
                "a letter must be a conjunction of literals (like 'a & !b')",
                text,
                start + offset,
                field=field,
            )

    walk(f)
    clash = pos & neg
    if clash:
        raise LTLSyntaxError(
            f"letter requires {sorted(clash)[0]!r} both true and false", text, start, field=field
        )
    return frozenset(pos)


def _split(text: str, start: int, end: int) -> list[tuple[int, int]]:
    parts, i = [], start
    for j in range(start, end):
        if text[j] == ";":
            parts.append((i, j))
            i = j + 1
    parts.append((i, end))
    return parts


def parse_word(
    text: str, *, field: str | None = None
) -> tuple[tuple[Letter, ...], tuple[Letter, ...]]:
    """Parse a lasso word; returns ``(prefix, cycle)`` of letters (frozensets).

    Raises
    ------
    LTLSyntaxError
        With the position of the offending character.
    """
    key = text.find("cycle")
    if key < 0:
        raise LTLSyntaxError("a lasso word must end with cycle{...}", text, len(text), field=field)
    j = key + len("cycle")
    while j < len(text) and text[j].isspace():
        j += 1
    if j >= len(text) or text[j] != "{":
        raise LTLSyntaxError("expected '{' after 'cycle'", text, j, field=field)
    close = text.find("}", j)
    if close < 0:
        raise LTLSyntaxError("missing '}' closing cycle{", text, len(text), field=field)
    if text[close + 1 :].strip():
        raise LTLSyntaxError(
            "nothing may follow cycle{...}", text, close + 1 + _lead(text[close + 1 :]), field=field
        )
    head = text[:key]
    prefix: list[Letter] = []
    if head.strip():
        h = head.rstrip()
        if not h.endswith(";"):
            raise LTLSyntaxError("expected ';' before cycle{", text, key, field=field)
        for a, b in _split(text, 0, len(h) - 1):
            prefix.append(_letter(text, a, b, field))
    if not text[j + 1 : close].strip():
        raise LTLSyntaxError("the cycle needs at least one letter", text, j + 1, field=field)
    cycle = [_letter(text, a, b, field) for a, b in _split(text, j + 1, close)]
    return tuple(prefix), tuple(cycle)


def _lead(s: str) -> int:
    return len(s) - len(s.lstrip())


def _fmt_letter(letter: Iterable[str]) -> str:
    names = sorted(letter)
    if not names:
        return "1"
    return " & ".join(f'"{a}"' if needs_quotes(a) else a for a in names)


def format_word(prefix: Sequence[Iterable[str]], cycle: Sequence[Iterable[str]]) -> str:
    """Print a lasso in the syntax :func:`parse_word` reads (positive literals only)."""
    parts = [_fmt_letter(a) for a in prefix]
    parts.append("cycle{" + "; ".join(_fmt_letter(a) for a in cycle) + "}")
    return "; ".join(parts)
