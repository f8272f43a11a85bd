"""Immutable, hash-consed LTL formulas (paper Sec. 2.5), negation normal form and a printer.

Every :class:`Formula` is interned: two structurally equal formulas are the same Python object,
so equality is identity, hashing is O(1) and a formula is a DAG in memory.  Build formulas with
the constructors of this module (:func:`ap`, :func:`land`, :func:`until`, ...) or with
:func:`secmarl.ltl.parse`.  ``str(f)`` prints Spot's infix syntax with the fewest parentheses
that parse back to the same tree (``parse(str(f)) is f``).

Operators (``Formula.op``): ``true false ap not and or xor implies equiv X F G U R W M``.

Examples
--------
>>> f = until(ap("a"), lnot(ap("b")))
>>> str(f)
'a U !b'
>>> str(nnf(lnot(f)))
'!a R b'
>>> land(ap("a"), ap("a")) is land(ap("a"), ap("a"))
True
"""

from __future__ import annotations

import re
from collections.abc import Iterator

__all__ = [
    "Formula",
    "TRUE",
    "FALSE",
    "ap",
    "lnot",
    "land",
    "lor",
    "lxor",
    "implies",
    "equiv",
    "next_",
    "eventually",
    "always",
    "until",
    "release",
    "weak_until",
    "strong_release",
    "nnf",
    "simplify",
    "conjunction",
    "disjunction",
    "needs_quotes",
]

UNARY = ("not", "X", "F", "G")
BINARY = ("and", "or", "xor", "implies", "equiv", "U", "R", "W", "M")
TEMPORAL = ("X", "F", "G", "U", "R", "W", "M")

# Spot's precedence, loosest first (parsetl.yy): -> <-> (right); | ; xor ; & ; U R W M (right);
# unary operators bind tightest.
LEVEL = {"implies": 0, "equiv": 0, "or": 1, "xor": 2, "and": 3, "U": 4, "R": 4, "W": 4, "M": 4}
RIGHT_ASSOC = frozenset({"implies", "equiv", "U", "R", "W", "M"})
_SYMBOL = {
    "and": "&",
    "or": "|",
    "xor": "xor",
    "implies": "->",
    "equiv": "<->",
    "U": "U",
    "R": "R",
    "W": "W",
    "M": "M",
}
_UNARY_LEVEL = 5
_ATOM_LEVEL = 6

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_RESERVED = frozenset({"xor", "U", "R", "V", "W", "M"})


class Formula:
    """An LTL formula node; interned, immutable.  Use the module constructors to build one.

    Attributes
    ----------
    op : str
        The operator (see the module docstring).
    args : tuple[Formula, ...]
        The operands (empty for ``true``, ``false`` and ``ap``).
    name : str | None
        The proposition's name when ``op == "ap"``.
    """

    __slots__ = ("op", "args", "name", "_hash", "_aps", "__weakref__")
    _table: dict[tuple, Formula] = {}

    op: str
    args: tuple[Formula, ...]
    name: str | None

    def __new__(cls, op: str, args: tuple[Formula, ...] = (), name: str | None = None) -> Formula:
        key = (op, name, *map(id, args))
        node = cls._table.get(key)
        if node is not None:
            return node
        _check(op, args, name)
        node = object.__new__(cls)
        object.__setattr__(node, "op", op)
        object.__setattr__(node, "args", args)
        object.__setattr__(node, "name", name)
        object.__setattr__(node, "_hash", hash((op, name, *(hash(a) for a in args))))
        object.__setattr__(node, "_aps", None)
        cls._table[key] = node
        return node

    def __setattr__(self, key, value):  # immutability
        raise AttributeError("Formula is immutable")

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        return self is other

    def __reduce__(self):  # re-intern on unpickling; as a flat node table, so any depth pickles
        return (_from_nodes, (_to_nodes(self),))

    def __repr__(self) -> str:
        return f"Formula({str(self)!r})"

    def __str__(self) -> str:
        return _print(self)

    # convenience operators -------------------------------------------------------------
    def __and__(self, other: Formula) -> Formula:
        return land(self, other)

    def __or__(self, other: Formula) -> Formula:
        return lor(self, other)

    def __invert__(self) -> Formula:
        return lnot(self)

    @property
    def aps(self) -> frozenset[str]:
        """The atomic propositions occurring in the formula."""
        if self._aps is None:
            for g in self.subformulas():  # children first: no recursion
                if g._aps is None:
                    if g.op == "ap":
                        out = frozenset((g.name,))
                    else:
                        out = frozenset().union(*(a._aps for a in g.args))
                    object.__setattr__(g, "_aps", out)
        return self._aps

    def subformulas(self) -> Iterator[Formula]:
        """Every distinct subformula, children before parents (post-order)."""
        seen: set[int] = set()
        stack: list[tuple[Formula, bool]] = [(self, False)]
        while stack:
            node, done = stack.pop()
            if done:
                yield node
                continue
            if id(node) in seen:
                continue
            seen.add(id(node))
            stack.append((node, True))
            stack.extend((a, False) for a in reversed(node.args) if id(a) not in seen)

    @property
    def size(self) -> int:
        """Number of distinct subformulas (DAG size)."""
        return sum(1 for _ in self.subformulas())

    @property
    def is_boolean(self) -> bool:
        """Whether the formula has no temporal operator."""
        return all(n.op not in TEMPORAL for n in self.subformulas())

    @property
    def is_literal(self) -> bool:
        """An atomic proposition or its negation."""
        return self.op == "ap" or (self.op == "not" and self.args[0].op == "ap")


_Node = tuple[str, str | None, tuple[int, ...]]


def _to_nodes(f: Formula) -> tuple[_Node, ...]:
    """``f`` as a flat table: ``(op, name, operand indices)`` per distinct subformula.

    Children come before parents and ``f`` is the last entry; iterative, so any depth works, and
    a shared subformula is stored once (the table is as large as the DAG, not the tree).
    """
    index: dict[int, int] = {}
    nodes: list[_Node] = []
    for g in f.subformulas():  # children first
        index[id(g)] = len(nodes)
        nodes.append((g.op, g.name, tuple(index[id(a)] for a in g.args)))
    return tuple(nodes)


def _from_nodes(nodes: tuple[_Node, ...]) -> Formula:
    """Rebuild (re-intern) the formula of a :func:`_to_nodes` table."""
    built: list[Formula] = []
    for op, name, args in nodes:
        built.append(Formula(op, tuple(built[i] for i in args), name))
    return built[-1]


_ARITY = {"true": 0, "false": 0, "ap": 0, **dict.fromkeys(UNARY, 1), **dict.fromkeys(BINARY, 2)}


def _check(op: str, args: tuple, name: str | None) -> None:
    arity = _ARITY.get(op)
    if arity is None:
        raise ValueError(f"unknown LTL operator {op!r}")
    if len(args) != arity or not all(isinstance(a, Formula) for a in args):
        raise ValueError(f"operator {op!r} takes {arity} Formula operand(s), got {args!r}")
    if (op == "ap") != isinstance(name, str):
        raise ValueError(f"only 'ap' nodes carry a name (op={op!r}, name={name!r})")


TRUE = Formula("true")
FALSE = Formula("false")


def ap(name: str) -> Formula:
    """The atomic proposition ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"an atomic proposition needs a non-empty name, got {name!r}")
    return Formula("ap", (), name)


def lnot(f: Formula) -> Formula:
    """``!f`` (no simplification)."""
    return Formula("not", (f,))


def land(f: Formula, g: Formula) -> Formula:
    """``f & g``."""
    return Formula("and", (f, g))


def lor(f: Formula, g: Formula) -> Formula:
    """``f | g``."""
    return Formula("or", (f, g))


def lxor(f: Formula, g: Formula) -> Formula:
    """``f xor g``."""
    return Formula("xor", (f, g))


def implies(f: Formula, g: Formula) -> Formula:
    """``f -> g``."""
    return Formula("implies", (f, g))


def equiv(f: Formula, g: Formula) -> Formula:
    """``f <-> g``."""
    return Formula("equiv", (f, g))


def next_(f: Formula) -> Formula:
    """``X f``."""
    return Formula("X", (f,))


def eventually(f: Formula) -> Formula:
    """``F f``."""
    return Formula("F", (f,))


def always(f: Formula) -> Formula:
    """``G f``."""
    return Formula("G", (f,))


def until(f: Formula, g: Formula) -> Formula:
    """``f U g``."""
    return Formula("U", (f, g))


def release(f: Formula, g: Formula) -> Formula:
    """``f R g`` (= ``!(!f U !g)``)."""
    return Formula("R", (f, g))


def weak_until(f: Formula, g: Formula) -> Formula:
    """``f W g`` (= ``f U g | G f``)."""
    return Formula("W", (f, g))


def strong_release(f: Formula, g: Formula) -> Formula:
    """``f M g`` (= ``f R g & F f``)."""
    return Formula("M", (f, g))


_BUILD = {
    "not": lnot,
    "and": land,
    "or": lor,
    "xor": lxor,
    "implies": implies,
    "equiv": equiv,
    "X": next_,
    "F": eventually,
    "G": always,
    "U": until,
    "R": release,
    "W": weak_until,
    "M": strong_release,
}


def conjunction(parts) -> Formula:
    """Left-nested conjunction of ``parts`` (``true`` if empty)."""
    out = None
    for p in parts:
        out = p if out is None else land(out, p)
    return TRUE if out is None else out


def disjunction(parts) -> Formula:
    """Left-nested disjunction of ``parts`` (``false`` if empty)."""
    out = None
    for p in parts:
        out = p if out is None else lor(out, p)
    return FALSE if out is None else out


# ---------------------------------------------------------------------------------------------
# negation normal form
# ---------------------------------------------------------------------------------------------

_DUAL = {"and": "or", "or": "and", "U": "R", "R": "U", "W": "M", "M": "W", "F": "G", "G": "F"}


def nnf(f: Formula) -> Formula:
    """Negation normal form: negations only on propositions; ``xor -> <->`` expanded.

    The result uses ``true false ap not(ap) and or X F G U R W M``.  Iterative (an explicit
    stack), so formulas nested thousands deep are fine.
    """
    memo: dict[tuple[int, bool], Formula] = {}

    def deps(g: Formula, neg: bool) -> list[tuple[Formula, bool]]:
        op = g.op
        if op in ("true", "false", "ap"):
            return []
        if op == "not":
            return [(g.args[0], not neg)]
        if op in ("and", "or", "U", "R", "W", "M", "F", "G", "X"):
            return [(a, neg) for a in g.args]
        if op == "implies":
            a, b = g.args
            return [(a, False), (b, True)] if neg else [(a, True), (b, False)]
        if op in ("equiv", "xor"):
            a, b = g.args
            return [(a, False), (a, True), (b, False), (b, True)]
        raise ValueError(f"unknown operator {op!r}")  # pragma: no cover

    def build(g: Formula, neg: bool) -> Formula:
        op = g.op

        def go(x: Formula, n: bool) -> Formula:
            return memo[(id(x), n)]

        if op == "true":
            return FALSE if neg else TRUE
        if op == "false":
            return TRUE if neg else FALSE
        if op == "ap":
            return lnot(g) if neg else g
        if op == "not":
            return go(g.args[0], not neg)
        if op in ("and", "or", "U", "R", "W", "M"):
            a, b = (go(x, neg) for x in g.args)
            return Formula(_DUAL[op] if neg else op, (a, b))
        if op in ("F", "G"):
            return Formula(_DUAL[op] if neg else op, (go(g.args[0], neg),))
        if op == "X":
            return next_(go(g.args[0], neg))
        if op == "implies":  # a -> b  ==  !a | b
            a, b = g.args
            return land(go(a, False), go(b, True)) if neg else lor(go(a, True), go(b, False))
        a, b = g.args  # equiv, xor
        if (op == "equiv") != neg:  # equivalence wanted
            return lor(land(go(a, False), go(b, False)), land(go(a, True), go(b, True)))
        return lor(land(go(a, False), go(b, True)), land(go(a, True), go(b, False)))

    stack = [(f, False)]
    while stack:
        g, neg = stack[-1]
        key = (id(g), neg)
        if key in memo:
            stack.pop()
            continue
        missing = [d for d in deps(g, neg) if (id(d[0]), d[1]) not in memo]
        if missing:
            stack.extend(missing)
            continue
        stack.pop()
        memo[key] = build(g, neg)
    return memo[(id(f), False)]


def _neg_lit(x: Formula) -> Formula | None:
    if x.op == "ap":
        return lnot(x)
    if x.op == "not" and x.args[0].op == "ap":
        return x.args[0]
    return None


def _simplify_node(op: str, args: tuple[Formula, ...], g: Formula) -> Formula:
    """One bottom-up rewrite step of :func:`simplify` (``args`` already simplified)."""
    out = Formula(op, args, g.name) if args else g
    if op == "and":
        a, b = args
        if a is FALSE or b is FALSE or _neg_lit(a) is b:
            return FALSE
        if a is TRUE:
            return b
        if b is TRUE or a is b:
            return a
        if a.op == b.op == "G" and "F" not in (a.args[0].op, b.args[0].op):  # G a & G b
            return _simplify_node("G", (_simplify_node("and", (a.args[0], b.args[0]), g),), g)
        if a.op == b.op == "X":  # X a & X b = X (a & b)
            return _simplify_node("X", (_simplify_node("and", (a.args[0], b.args[0]), g),), g)
    elif op == "or":
        a, b = args
        if a is TRUE or b is TRUE or _neg_lit(a) is b:
            return TRUE
        if a is FALSE:
            return b
        if b is FALSE or a is b:
            return a
        if a.op == b.op == "F":  # F a | F b = F (a | b)
            return _simplify_node("F", (_simplify_node("or", (a.args[0], b.args[0]), g),), g)
        if a.op == b.op == "X":  # X a | X b = X (a | b)
            return _simplify_node("X", (_simplify_node("or", (a.args[0], b.args[0]), g),), g)
    elif op == "X":
        (a,) = args
        if a is TRUE or a is FALSE:
            return a
    elif op == "F":
        (a,) = args
        if a is TRUE or a is FALSE or a.op == "F" or a.op == "G" and a.args[0].op == "F":
            return a
    elif op == "G":
        (a,) = args
        if a is TRUE or a is FALSE or a.op == "G" or a.op == "F" and a.args[0].op == "G":
            return a
    elif op in ("U", "M"):
        a, b = args
        if b is FALSE:
            return FALSE
        if b is TRUE and op == "U":
            return TRUE
        if a is b:
            return a
        if b.op == op and b.args[0] is a:  # a U (a U b) = a U b, a M (a M b) = a M b
            return b
        if op == "U" and a is TRUE:
            return _simplify_node("F", (b,), g)
        if op == "U" and a is FALSE or op == "M" and a is TRUE:
            return b
        if op == "M" and b is TRUE:
            return _simplify_node("F", (a,), g)
    elif op in ("R", "W"):
        a, b = args
        if b is TRUE and op == "R":
            return TRUE
        if a is b:
            return a
        if b.op == op and b.args[0] is a:  # a R (a R b) = a R b, a W (a W b) = a W b
            return b
        if op == "R" and a is FALSE:
            return _simplify_node("G", (b,), g)
        if op == "R" and a is TRUE:
            return b
        if op == "R" and b is FALSE:
            return FALSE
        if op == "W" and b is TRUE or op == "W" and a is TRUE:
            return TRUE
        if op == "W" and a is FALSE:
            return b
        if op == "W" and b is FALSE:
            return _simplify_node("G", (a,), g)
    return out


def simplify(f: Formula) -> Formula:
    """Cheap, language-preserving rewrites of an NNF formula (bottom-up, iterative).

    Constant folding, idempotence (``a & a``), complementary literals (``a & !a``),
    ``X true = true``, ``F F a = F a``, ``G G a = G a``, ``F G F a = G F a``,
    ``G F G a = F G a``, ``true U b = F b``, ``false R b = G b``, ``a U a = a``,
    ``F a | F b = F (a | b)``, ``G a & G b = G (a & b)``, ``X a & X b = X (a & b)``,
    ``X a | X b = X (a | b)`` and similar.
    """
    memo: dict[int, Formula] = {}
    for g in f.subformulas():  # children first: no recursion
        memo[id(g)] = _simplify_node(g.op, tuple(memo[id(a)] for a in g.args), g)
    return memo[id(f)]


# ---------------------------------------------------------------------------------------------
# printing
# ---------------------------------------------------------------------------------------------


def needs_quotes(name: str) -> bool:
    """Whether proposition ``name`` must be double-quoted to parse back as itself."""
    if not _IDENT.match(name):
        return True
    if name.lower() in ("true", "false") or name in _RESERVED:
        return True
    return name[0] in "FGX" and (len(name) == 1 or not name[1].isdigit())


def _print_ap(name: str) -> str:
    if needs_quotes(name):
        return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return name


def _level(f: Formula) -> int:
    if f.op in LEVEL:
        return LEVEL[f.op]
    if f.op in UNARY:
        return _UNARY_LEVEL
    return _ATOM_LEVEL


def _print(f: Formula) -> str:
    # Pieces are written left to right from an explicit stack (no recursion, and linear in the
    # output: a memo of every subformula's text would copy a chain of n terms n times).
    out: list[str] = []
    stack: list[Formula | str] = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, str):
            out.append(g)
            continue
        op = g.op
        if op == "true" or op == "false":
            out.append(op)
        elif op == "ap":
            out.append(_print_ap(g.name))
        elif op in UNARY:
            (a,) = g.args
            out.append("!" if op == "not" else f"{op} ")
            _push(stack, a, _level(a) < _UNARY_LEVEL)
        else:
            lvl = LEVEL[op]
            a, b = g.args
            la, lb = _level(a), _level(b)
            right = op in RIGHT_ASSOC
            _push(stack, b, lb < lvl or (lb == lvl and not right))  # popped last
            stack.append(f" {_SYMBOL[op]} ")
            _push(stack, a, la < lvl or (la == lvl and right))
    return "".join(out)


def _push(stack: list, child: Formula, parens: bool) -> None:
    """Schedule ``child`` (in parentheses if ``parens``) to be written next."""
    if parens:
        stack += [")", child, "("]
    else:
        stack.append(child)


def rebuild(op: str, args: tuple[Formula, ...]) -> Formula:
    """Construct ``op(args)`` through the public constructors (used by the parser)."""
    return _BUILD[op](*args)
