"""Parser for Spot's infix LTL syntax.

Grammar (Spot's ``parsetl.yy``; loosest binding first):

======================================  ======================  =============
operators                               meaning                 associativity
======================================  ======================  =============
``->  =>  <->  <=>``                    implies, equivalent     right
``|  ||``                               or                      left
``xor  ^``                              exclusive or            left
``&  &&``                               and                     left
``U  R  V  W  M``                       until, release, ...     right
``!  ~  X  F  G  []  <>``               unary prefix            (tightest)
======================================  ======================  =============

So ``!a U b`` is ``(!a) U b``, ``F a U b`` is ``(F a) U b``, ``a U b U c`` is
``a U (b U c)`` and ``a -> b -> c`` is ``a -> (b -> c)``.  Constants: ``true false 1 0``
(the words case-insensitive).  Propositions: identifiers ``[A-Za-z_][A-Za-z0-9_]*`` or
double-quoted names (``"x-1"``; ``\\"`` and ``\\\\`` escape).  As in Spot, an identifier that
starts with ``F``, ``G`` or ``X`` not followed by a digit is that operator applied to the rest
(``GFa`` is ``G F a``; ``X1`` is a proposition); ``aUb`` is one proposition.

Examples
--------
>>> str(parse("[]<>a -> GF b"))
'G F a -> G F b'
>>> str(parse("!a U b U c"))
'!a U b U c'
>>> try:
...     parse("a & (b")
... except LTLSyntaxError as err:
...     print(err.position, err.message)
6 expected ')' to close the '(' at position 4, got end of formula
"""

from __future__ import annotations

from dataclasses import dataclass

from secmarl.errors import ArgumentTypeError, LTLSyntaxError
from secmarl.ltl.formula import (
    FALSE,
    LEVEL,
    RIGHT_ASSOC,
    TRUE,
    Formula,
    ap,
    rebuild,
)
from secmarl.ltl.labels import agent_index_problem

__all__ = ["parse", "tokenize", "Token"]


@dataclass(frozen=True)
class Token:
    """A lexical token; ``kind`` is ``binop unop const ap ( ) end``."""

    kind: str
    value: str
    pos: int


_PUNCT = (  # longest first
    ("<->", "binop", "equiv"),
    ("<=>", "binop", "equiv"),
    ("->", "binop", "implies"),
    ("=>", "binop", "implies"),
    ("&&", "binop", "and"),
    ("||", "binop", "or"),
    ("/\\", "binop", "and"),
    ("\\/", "binop", "or"),
    ("[]", "unop", "G"),
    ("<>", "unop", "F"),
    ("&", "binop", "and"),
    ("|", "binop", "or"),
    ("^", "binop", "xor"),
    ("!", "unop", "not"),
    ("~", "unop", "not"),
    ("(", "(", "("),
    (")", ")", ")"),
)
_WORD_OPS = {"U": "U", "R": "R", "V": "R", "W": "W", "M": "M", "xor": "xor"}
_PUNCT_AT: dict[str, list[tuple[str, str, str]]] = {}  # by first character, longest first
for _sym in _PUNCT:
    _PUNCT_AT.setdefault(_sym[0][0], []).append(_sym)


def _ident_char(c: str) -> bool:
    return c.isascii() and (c.isalnum() or c == "_")


def tokenize(text: str, *, field: str | None = None) -> list[Token]:
    """Split ``text`` into tokens; raises :class:`LTLSyntaxError` on a bad character."""
    out: list[Token] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
            continue
        for sym, kind, value in _PUNCT_AT.get(c, ()):
            if text.startswith(sym, i):
                out.append(Token(kind, value, i))
                i += len(sym)
                break
        else:
            if c == '"':
                j, buf = i + 1, []
                while j < n and text[j] != '"':
                    if text[j] == "\\" and j + 1 < n:
                        j += 1
                    buf.append(text[j])
                    j += 1
                if j >= n:
                    raise LTLSyntaxError(
                        "unterminated double-quoted proposition", text, i, field=field
                    )
                if not buf:
                    raise LTLSyntaxError("empty proposition name", text, i, field=field)
                _check_index("".join(buf), text, i, field)
                out.append(Token("ap", "".join(buf), i))
                i = j + 1
            elif c.isdigit():
                j = i
                while j < n and _ident_char(text[j]):
                    j += 1
                word = text[i:j]
                if word not in ("0", "1"):
                    raise LTLSyntaxError(
                        f"unexpected {word!r}: only the constants 0 and 1 may start with a digit",
                        text,
                        i,
                        field=field,
                    )
                out.append(Token("const", "true" if word == "1" else "false", i))
                i = j
            elif c.isascii() and (c.isalpha() or c == "_"):
                j = i
                while j < n and _ident_char(text[j]):
                    j += 1
                word = text[i:j]
                if word.lower() in ("true", "false"):
                    out.append(Token("const", word.lower(), i))
                    i = j
                elif word in _WORD_OPS:
                    out.append(Token("binop", _WORD_OPS[word], i))
                    i = j
                elif word[0] in "FGX" and (len(word) == 1 or not word[1].isdigit()):
                    out.append(Token("unop", word[0], i))  # GFa = G F a
                    i += 1
                else:
                    _check_index(word, text, i, field)
                    out.append(Token("ap", word, i))
                    i = j
            else:
                raise LTLSyntaxError(f"unexpected character {c!r}", text, i, field=field)
    out.append(Token("end", "", n))
    return out


def _check_index(name: str, text: str, pos: int, field: str | None) -> None:
    """Refuse an agent suffix ``_k`` too long to be an agent index (position: the digits)."""
    problem = agent_index_problem(name)
    if problem is not None:
        digits = len(name) - len(name.rstrip("0123456789"))
        at = pos + len(name) - digits + (1 if text[pos] == '"' else 0)
        raise LTLSyntaxError(problem, text, min(at, len(text)), field=field)


def _describe(tok: Token) -> str:
    if tok.kind == "end":
        return "end of formula"
    if tok.kind == "ap":
        return f"proposition {tok.value!r}"
    if tok.kind == "const":
        return f"constant {tok.value}"
    return f"operator {tok.value!r}" if tok.kind in ("binop", "unop") else f"{tok.kind!r}"


class _Parser:
    """Operator-precedence parser with explicit stacks: no recursion, any nesting depth."""

    def __init__(self, text: str, field: str | None) -> None:
        self.text = text
        self.field = field
        self.toks = tokenize(text, field=field)

    def error(self, message: str, pos: int) -> LTLSyntaxError:
        return LTLSyntaxError(message, self.text, pos, field=self.field)

    def parse(self) -> Formula:
        ops: list[Token] = []  # pending unop, "(" and binop tokens
        vals: list[Formula] = []

        def apply_unary() -> None:
            while ops and ops[-1].kind == "unop":
                vals.append(rebuild(ops.pop().value, (vals.pop(),)))

        def reduce(min_level: int, right: bool) -> None:
            # pop binary operators that bind at least as tightly as the incoming one
            while ops and ops[-1].kind == "binop":
                lvl = LEVEL[ops[-1].value]
                if lvl < min_level or (lvl == min_level and right):
                    return
                op = ops.pop().value
                b = vals.pop()
                vals.append(rebuild(op, (vals.pop(), b)))

        def open_paren() -> Token | None:
            return next((t for t in reversed(ops) if t.kind == "("), None)

        expect_operand = True
        for tok in self.toks:
            if expect_operand:
                if tok.kind == "unop" or tok.kind == "(":
                    ops.append(tok)
                    continue
                if tok.kind == "ap":
                    vals.append(ap(tok.value))
                elif tok.kind == "const":
                    vals.append(TRUE if tok.value == "true" else FALSE)
                elif not self.text.strip():
                    raise self.error("empty formula", 0)
                else:
                    raise self.error(f"expected a formula, got {_describe(tok)}", tok.pos)
                apply_unary()
                expect_operand = False
                continue
            if tok.kind == "binop":
                reduce(LEVEL[tok.value], tok.value in RIGHT_ASSOC)
                ops.append(tok)
                expect_operand = True
                continue
            if tok.kind == ")":
                reduce(0, False)
                if not ops:
                    raise self.error("unmatched ')'", tok.pos)
                ops.pop()  # the "("
                apply_unary()
                continue
            paren = open_paren()
            if paren is not None:
                raise self.error(
                    f"expected ')' to close the '(' at position {paren.pos}, got {_describe(tok)}",
                    tok.pos,
                )
            if tok.kind != "end":
                raise self.error(f"expected a binary operator, got {_describe(tok)}", tok.pos)
            reduce(0, False)
            break
        (f,) = vals
        return f


def parse(text: str, *, field: str | None = None) -> Formula:
    """Parse an LTL formula written in Spot's infix syntax.

    Parameters
    ----------
    text
        The formula, e.g. ``"G F (scan_1 & F encode_1) & G !obs"``.
    field
        Optional field name used in error messages (e.g. ``"task.ltl"``).

    Returns
    -------
    Formula
        The interned formula tree (no simplification is applied).

    Raises
    ------
    LTLSyntaxError
        With the 0-based position of the offending character and a caret line.

    Examples
    --------
    >>> str(parse("a -> b -> c"))
    'a -> b -> c'
    >>> str(parse("(a -> b) -> c"))
    '(a -> b) -> c'
    """
    if not isinstance(text, str):
        raise ArgumentTypeError(
            f"parse() needs a str, got {type(text).__name__}", field=field or "text"
        )
    return _Parser(text, field).parse()
