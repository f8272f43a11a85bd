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

import re
from collections.abc import Iterable, Sequence

from secmarl.errors import LTLSyntaxError
from secmarl.ltl.automaton import Letter
from secmarl.ltl.formula import needs_quotes
from secmarl.ltl.parser import parse

__all__ = ["parse_word", "format_word"]


def _plain(name: str) -> bool:
    """Whether ``name`` reads as itself, unquoted, in the LTL syntax (cheap test first)."""
    if name.isascii() and name.isidentifier() and name[0] not in "FGXUMRVWxtfTF":
        return True  # not a constant, operator word, nor F/G/X + rest
    return bool(name) and not needs_quotes(name)


def _simple_letter(chunk: str) -> tuple[set[str], set[str]] | None:
    """``(positive, negative)`` of a plain conjunction of literals, or ``None`` (use the parser).

    The common form (``a & !b``, ``1``, ``true``) is read with string operations; anything else
    (quotes, parentheses, other operators, ``Fa`` = ``F a``) goes to the LTL parser.
    """
    if '"' in chunk:
        return _quoted_letter(chunk)
    pos: set[str] = set()
    neg: set[str] = set()
    parts = chunk.split("&")
    if len(parts) == 1 and parts[0].strip().lower() in ("1", "true"):
        return pos, neg
    for part in parts:
        name = part.strip()
        target = pos
        if name.startswith("!"):
            name, target = name[1:].lstrip(), neg
        if not _plain(name):
            return None
        target.add(name)
    return pos, neg


def _quoted_letter(chunk: str) -> tuple[set[str], set[str]] | None:
    """:func:`_simple_letter` for a chunk with double-quoted names (a quoted name may hold
    ``&``, so the chunk is scanned character by character)."""
    pos: set[str] = set()
    neg: set[str] = set()
    i, n = 0, len(chunk)
    while True:
        while i < n and chunk[i].isspace():
            i += 1
        target = pos
        if i < n and chunk[i] == "!":
            target = neg
            i += 1
            while i < n and chunk[i].isspace():
                i += 1
        if i < n and chunk[i] == '"':
            j, buf = i + 1, []
            while j < n and chunk[j] != '"':
                if chunk[j] == "\\" and j + 1 < n:
                    j += 1
                buf.append(chunk[j])
                j += 1
            if j >= n or not buf:
                return None  # the parser reports it
            name, i = "".join(buf), j + 1
        else:
            j = i
            while j < n and (chunk[j].isascii() and (chunk[j].isalnum() or chunk[j] == "_")):
                j += 1
            name, i = chunk[i:j], j
            if not _plain(name):
                return None
        target.add(name)
        while i < n and chunk[i].isspace():
            i += 1
        if i == n:
            return pos, neg
        if chunk[i] != "&" or chunk.startswith("&&", i):
            return None
        i += 1


def _letter(text: str, start: int, end: int, field: str | None) -> Letter:
    chunk = text[start:end]
    if not chunk.strip():
        raise LTLSyntaxError("empty letter", text, start, field=field)
    simple = _simple_letter(chunk)
    if simple is not None:
        pos, neg = simple
    else:
        pos, neg = _parsed_letter(text, start, chunk, field)
    clash = pos & neg
    if clash:
        raise LTLSyntaxError(
            f"letter requires {sorted(clash)[0]!r} both true and false", text, start, field=field
        )
    return frozenset(pos)


def _parsed_letter(text: str, start: int, chunk: str, field: str | None):
    """A letter through the LTL parser (positions shifted to the whole word's)."""
    try:
        f = parse(chunk)
    except LTLSyntaxError as err:
        raise LTLSyntaxError(err.message, text, start + err.position, field=field) from None
    pos: set[str] = set()
    neg: set[str] = set()
    stack = [f]
    while stack:
        g = stack.pop()
        if g.op == "and":
            stack.extend(g.args)
        elif g.op == "ap":
            pos.add(g.name)
        elif g.op == "not" and g.args[0].op == "ap":
            neg.add(g.args[0].name)
        elif g.op != "true":
            raise LTLSyntaxError(
                "a letter must be a conjunction of literals (like 'a & !b')",
                text,
                start + _lead(chunk),
                field=field,
            )
    return pos, neg


_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|(?P<open>")|[;{}]|(?<![A-Za-z0-9_])cycle(?![A-Za-z0-9_])')


def _scan(text: str, field: str | None) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """One pass over the word: the ``(start, end)`` spans of the prefix and cycle letters.

    ``cycle`` is the keyword only as a whole identifier followed by ``{`` (so ``bicycle``, and
    a proposition named ``cycle`` elsewhere, are propositions); ``;``, ``{`` and ``}`` inside
    a double-quoted name are part of the name.
    """
    if '"' not in text:
        fast = _scan_unquoted(text)
        if fast is not None:
            return fast
    n = len(text)
    prefix: list[tuple[int, int]] = []
    cycle: list[tuple[int, int]] = []
    letters = prefix
    begin = 0  # start of the current letter
    brace = -1  # position of the cycle's '{'
    for m in _TOKEN.finditer(text):
        i, tok = m.start(), m.group()
        if i < begin:
            continue  # the '{' of cycle{, already consumed
        if m.group("open") is not None:
            raise LTLSyntaxError("unterminated double-quoted proposition", text, i, field=field)
        if tok == ";":
            letters.append((begin, i))
            begin = i + 1
        elif tok == "cycle":
            if brace >= 0:
                continue  # a proposition named cycle inside the cycle
            k = m.end()
            while k < n and text[k].isspace():
                k += 1
            if k < n and text[k] == "{":
                if text[begin:i].strip():
                    raise LTLSyntaxError("expected ';' before cycle{", text, i, field=field)
                brace, letters, begin = k, cycle, k + 1
        elif tok == "}" and brace >= 0:
            if not text[brace + 1 : i].strip():
                raise LTLSyntaxError(
                    "the cycle needs at least one letter", text, brace + 1, field=field
                )
            cycle.append((begin, i))
            rest = text[i + 1 :]
            if rest.strip():
                raise LTLSyntaxError(
                    "nothing may follow cycle{...}", text, i + 1 + _lead(rest), field=field
                )
            return prefix, cycle
        elif tok in "{}":
            raise LTLSyntaxError(f"unexpected {tok!r}", text, i, field=field)
    if brace >= 0:
        raise LTLSyntaxError("missing '}' closing cycle{", text, n, field=field)
    raise LTLSyntaxError("a lasso word must end with cycle{...}", text, n, field=field)


_KEYWORD = re.compile(r"(?<![A-Za-z0-9_])cycle\s*\{")


def _spans(text: str, lo: int, hi: int) -> list[tuple[int, int]]:
    """``(start, end)`` of the ``;``-separated pieces of ``text[lo:hi]``."""
    out = []
    a = lo
    for piece in text[lo:hi].split(";"):
        out.append((a, a + len(piece)))
        a += len(piece) + 1
    return out


def _scan_unquoted(text: str) -> tuple[list, list] | None:
    """:func:`_scan` for a well-formed word without quotes at C speed; ``None``: use the
    careful scan (which also finds the error)."""
    m = _KEYWORD.search(text)
    if m is None:
        return None
    key, brace = m.start(), m.end() - 1
    close = text.find("}", brace)
    head = text[:key]
    if close < 0 or text[close + 1 :].strip() or "{" in head or "}" in head:
        return None
    if "{" in text[brace + 1 : close] or not text[brace + 1 : close].strip():
        return None
    h = head.rstrip()
    if h and not h.endswith(";"):
        return None
    prefix = _spans(text, 0, len(h) - 1) if h else []
    return prefix, _spans(text, brace + 1, close)


def parse_word(
    text: str, *, field: str | None = None
) -> tuple[tuple[Letter, ...], tuple[Letter, ...]]:
    """Parse a lasso word; returns ``(prefix, cycle)`` of letters (frozensets).

    Linear time: the word is scanned once and each letter is read on its own (10^5 letters
    take a fraction of a second).

    Raises
    ------
    LTLSyntaxError
        With the position of the offending character.
    """
    prefix, cycle = _scan(text, field)
    seen: dict[str, Letter] = {}  # traces repeat letters: read each distinct one once

    def letter(a: int, b: int) -> Letter:
        chunk = text[a:b]
        hit = seen.get(chunk)
        if hit is None:
            hit = seen[chunk] = _letter(text, a, b, field)
        return hit

    return tuple(letter(a, b) for a, b in prefix), tuple(letter(a, b) for a, b in cycle)


def _lead(s: str) -> int:
    return len(s) - len(s.lstrip())


def _fmt_letter(letter: Iterable[str]) -> str:
    names = sorted(letter)
    if not names:
        return "1"
    return " & ".join(_quote(a) if needs_quotes(a) else a for a in names)


def _quote(name: str) -> str:
    """``name`` double-quoted, with ``\\`` and ``"`` escaped (as the parser reads them)."""
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def format_word(prefix: Sequence[Iterable[str]], cycle: Sequence[Iterable[str]]) -> str:
    """Print a lasso in the syntax :func:`parse_word` reads (positive literals only)."""
    parts = [_fmt_letter(a) for a in prefix]
    parts.append("cycle{" + "; ".join(_fmt_letter(a) for a in cycle) + "}")
    return "; ".join(parts)
