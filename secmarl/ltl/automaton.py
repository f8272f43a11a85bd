"""Nondeterministic Büchi automata with guards in disjunctive normal form (paper Sec. 2.5).

A :class:`BuchiAutomaton` ``(S, S0, F, 2^AP, delta)`` has states ``0..n_states-1``; ``delta`` is
given by :class:`Edge` objects, at most one per ``(source, target)`` pair, each carrying a
:class:`Guard`: a disjunction of :class:`Cube` (conjunctions of literals).  A *letter* is the
frozenset of propositions that are true; propositions outside ``aps`` are ignored.  Acceptance
is state-based: a run is accepting iff it visits ``accepting`` infinitely often.

Examples
--------
>>> a = Cube(frozenset({"a"}), frozenset())
>>> aut = BuchiAutomaton(2, (0,), frozenset({1}),
...     (Edge(0, 0, Guard.true()), Edge(0, 1, Guard((a,))), Edge(1, 1, Guard((a,)))),
...     frozenset({"a"}))                                      # F G a
>>> aut.successors(0, frozenset({"a"}))
(0, 1)
>>> sorted(aut.step({0, 1}, frozenset()))
[0]
>>> aut.distance_to_accepting()
(1, 0)
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from secmarl.ltl.formula import needs_quotes

__all__ = ["Cube", "Guard", "Edge", "BuchiAutomaton", "Letter", "strongly_connected_components"]

Letter = frozenset[str]

_CACHE_LIMIT = 1 << 16


def _lit(name: str) -> str:
    return f'"{name}"' if needs_quotes(name) else name


@dataclass(frozen=True, slots=True)
class Cube:
    """A conjunction of literals: every ``pos`` proposition true, every ``neg`` one false.

    A cube with empty ``pos`` and ``neg`` is ``true``.  ``pos`` and ``neg`` are disjoint.
    """

    pos: frozenset[str] = frozenset()
    neg: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        if not isinstance(self.pos, frozenset):
            object.__setattr__(self, "pos", frozenset(self.pos))
        if not isinstance(self.neg, frozenset):
            object.__setattr__(self, "neg", frozenset(self.neg))
        if self.pos & self.neg:
            raise ValueError(f"contradictory cube: {sorted(self.pos & self.neg)} both ways")

    def holds(self, letter: Letter) -> bool:
        """Whether ``letter`` (the set of true propositions) satisfies the cube."""
        return self.pos.issubset(letter) and self.neg.isdisjoint(letter)

    def implies(self, other: Cube) -> bool:
        """Whether every letter satisfying ``self`` satisfies ``other``."""
        return other.pos <= self.pos and other.neg <= self.neg

    @property
    def is_true(self) -> bool:
        return not self.pos and not self.neg

    def __str__(self) -> str:
        lits = [(p, _lit(p)) for p in self.pos] + [(n, "!" + _lit(n)) for n in self.neg]
        return " & ".join(s for _, s in sorted(lits)) if lits else "1"


@dataclass(frozen=True, slots=True)
class Guard:
    """A disjunction of :class:`Cube` (DNF).  ``Guard(())`` is false; ``Guard((Cube(),))`` true."""

    cubes: tuple[Cube, ...] = ()

    @staticmethod
    def true() -> Guard:
        return Guard((Cube(),))

    @staticmethod
    def false() -> Guard:
        return Guard(())

    def holds(self, letter: Letter) -> bool:
        """Whether ``letter`` satisfies some cube."""
        for c in self.cubes:  # noqa: SIM110 - a plain loop is faster than any() here
            if c.pos.issubset(letter) and c.neg.isdisjoint(letter):
                return True
        return False

    @property
    def is_false(self) -> bool:
        return not self.cubes

    @property
    def is_true(self) -> bool:
        return any(c.is_true for c in self.cubes)

    @property
    def aps(self) -> frozenset[str]:
        return frozenset().union(*(c.pos | c.neg for c in self.cubes))

    def __str__(self) -> str:
        if not self.cubes:
            return "0"
        parts = sorted(str(c) for c in self.cubes)
        if len(parts) == 1:
            return parts[0]
        return " | ".join(f"({p})" if "&" in p else p for p in parts)

    def to_json(self) -> list[dict[str, list[str]]]:
        return [{"pos": sorted(c.pos), "neg": sorted(c.neg)} for c in self.cubes]


@dataclass(frozen=True, slots=True)
class Edge:
    """A transition ``source -> target`` taken on every letter satisfying ``guard``."""

    source: int
    target: int
    guard: Guard


def strongly_connected_components(
    n: int, succ: Callable[[int], Iterable[int]], roots: Iterable[int] | None = None
) -> list[list[int]]:
    """Tarjan's algorithm (iterative) over nodes ``0..n-1`` reachable from ``roots``.

    Returns the SCCs in reverse topological order (sinks first).
    """
    index = [-1] * n
    low = [0] * n
    on_stack = [False] * n
    stack: list[int] = []
    out: list[list[int]] = []
    counter = 0
    for root in range(n) if roots is None else roots:
        if index[root] != -1:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        work = [(root, iter(succ(root)))]
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if index[w] == -1:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack[w] = True
                    work.append((w, iter(succ(w))))
                    advanced = True
                    break
                if on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
            if advanced:
                continue
            work.pop()
            if work:
                u = work[-1][0]
                if low[v] < low[u]:
                    low[u] = low[v]
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    comp.append(w)
                    if w == v:
                        break
                out.append(comp)
    return out


@dataclass(frozen=True)
class BuchiAutomaton:
    """A nondeterministic Büchi automaton over letters ``frozenset[str]``.

    Parameters
    ----------
    n_states
        States are ``0..n_states-1``.
    initial
        Initial states (sorted, distinct).
    accepting
        Büchi accepting states.
    edges
        At most one :class:`Edge` per ``(source, target)``; guards are never false.
    aps
        The atomic propositions the guards may mention.

    Notes
    -----
    ``successors`` caches, per distinct letter, the whole successor table (one tuple per state),
    so the planner's hot loop costs one dictionary lookup per call.
    """

    n_states: int
    initial: tuple[int, ...]
    accepting: frozenset[int]
    edges: tuple[Edge, ...]
    aps: frozenset[str]
    _out: tuple[tuple[tuple[Guard, int], ...], ...] = field(
        init=False, repr=False, compare=False, hash=False
    )
    _tables: dict = field(init=False, repr=False, compare=False, hash=False)
    _distance: list = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "initial", tuple(self.initial))
        object.__setattr__(self, "accepting", frozenset(self.accepting))
        object.__setattr__(self, "aps", frozenset(self.aps))
        object.__setattr__(self, "edges", tuple(self.edges))
        states = range(self.n_states)
        for s in (*self.initial, *self.accepting):
            if s not in states:
                raise ValueError(f"state {s} out of range 0..{self.n_states - 1}")
        out: list[list[tuple[Guard, int]]] = [[] for _ in states]
        for e in self.edges:
            if e.source not in states or e.target not in states:
                raise ValueError(f"edge {e.source}->{e.target} out of range")
            extra = e.guard.aps - self.aps
            if extra:
                raise ValueError(f"edge {e.source}->{e.target} mentions {sorted(extra)} not in aps")
            if not e.guard.is_false:
                out[e.source].append((e.guard, e.target))
        object.__setattr__(self, "_out", tuple(tuple(o) for o in out))
        object.__setattr__(self, "_tables", {})
        object.__setattr__(self, "_distance", [])

    # -- transitions ----------------------------------------------------------------------
    def out_edges(self, state: int) -> tuple[tuple[Guard, int], ...]:
        """``(guard, target)`` pairs leaving ``state``."""
        return self._out[state]

    def table(self, letter: Letter) -> tuple[tuple[int, ...], ...]:
        """Successor table for one letter: ``table(letter)[s] == successors(s, letter)``."""
        tables = self._tables
        hit = tables.get(letter)
        if hit is not None:
            return hit
        key = letter & self.aps if not letter <= self.aps else frozenset(letter)
        hit = tables.get(key)
        if hit is None:
            hit = tuple(tuple(sorted({t for g, t in outs if g.holds(key)})) for outs in self._out)
            if len(tables) >= _CACHE_LIMIT:
                tables.clear()
            tables[key] = hit
        tables[letter] = hit
        return hit

    def successors(self, state: int, letter: Letter) -> tuple[int, ...]:
        """States reachable from ``state`` by reading ``letter`` (sorted)."""
        if not isinstance(letter, frozenset):
            letter = frozenset(letter)
        return self.table(letter)[state]

    def step(self, states: Iterable[int], letter: Letter) -> frozenset[int]:
        """The set of states reachable from any of ``states`` by reading ``letter``."""
        if not isinstance(letter, frozenset):
            letter = frozenset(letter)
        tab = self.table(letter)
        out: set[int] = set()
        for s in states:
            out.update(tab[s])
        return frozenset(out)

    def transition_table(
        self, letters: Sequence[Letter]
    ) -> tuple[tuple[tuple[int, ...], ...], ...]:
        """``result[i][s]`` = successors of state ``s`` on ``letters[i]`` (letters x states)."""
        return tuple(self.table(frozenset(a)) for a in letters)

    def transition_matrix(self, letters: Sequence[Letter]):
        """Boolean array ``M[i, s, t]``: ``t`` is a successor of ``s`` on ``letters[i]``."""
        import numpy as np

        mat = np.zeros((len(letters), self.n_states, self.n_states), dtype=bool)
        for i, tab in enumerate(self.transition_table(letters)):
            for s, targets in enumerate(tab):
                mat[i, s, list(targets)] = True
        return mat

    def run(self, word: Iterable[Letter], states: Iterable[int] | None = None) -> frozenset[int]:
        """States reached after reading the finite ``word`` (from ``initial`` by default)."""
        cur = frozenset(self.initial if states is None else states)
        for letter in word:
            cur = self.step(cur, letter)
        return cur

    # -- graph properties ----------------------------------------------------------------
    def _graph_succ(self, s: int) -> list[int]:
        return [t for _, t in self._out[s]]

    def distance_to_accepting(self) -> tuple[float, ...]:
        """Per state, the fewest edges to an accepting state lying on a cycle (``inf`` if none).

        A state with a finite distance has a non-empty language (some infinite word is accepted
        from it); ``0`` marks accepting states on a cycle.  Computed once and cached.
        """
        if self._distance:
            return self._distance[0]
        n = self.n_states
        sccs = strongly_connected_components(n, self._graph_succ)
        on_cycle = [False] * n
        for comp in sccs:
            if len(comp) > 1:
                for s in comp:
                    on_cycle[s] = True
            else:
                s = comp[0]
                on_cycle[s] = s in self._graph_succ(s)
        pred: list[list[int]] = [[] for _ in range(n)]
        for s in range(n):
            for t in set(self._graph_succ(s)):
                pred[t].append(s)
        dist: list[float] = [math.inf] * n
        queue: deque[int] = deque()
        for s in sorted(self.accepting):
            if on_cycle[s]:
                dist[s] = 0
                queue.append(s)
        while queue:
            t = queue.popleft()
            for s in pred[t]:
                if dist[s] == math.inf:
                    dist[s] = dist[t] + 1
                    queue.append(s)
        result = tuple(int(d) if d != math.inf else math.inf for d in dist)
        self._distance.append(result)
        return result

    def nonempty_states(self) -> frozenset[int]:
        """States from which some infinite word is accepted."""
        return frozenset(s for s, d in enumerate(self.distance_to_accepting()) if d != math.inf)

    def is_empty(self) -> bool:
        """Whether the automaton accepts no word."""
        live = self.nonempty_states()
        return not any(s in live for s in self.initial)

    # -- output -------------------------------------------------------------------------
    def to_json(self) -> dict:
        """A JSON-serialisable dict (``from_json`` reads it back)."""
        return {
            "n_states": self.n_states,
            "initial": list(self.initial),
            "accepting": sorted(self.accepting),
            "aps": sorted(self.aps),
            "edges": [
                {
                    "source": e.source,
                    "target": e.target,
                    "guard": e.guard.to_json(),
                    "label": str(e.guard),
                }
                for e in self.edges
            ],
        }

    @staticmethod
    def from_json(data: dict | str) -> BuchiAutomaton:
        """Inverse of :meth:`to_json` (accepts the dict or its JSON text)."""
        if isinstance(data, str):
            data = json.loads(data)
        try:
            edges = tuple(
                Edge(
                    int(e["source"]),
                    int(e["target"]),
                    Guard(
                        tuple(Cube(frozenset(c["pos"]), frozenset(c["neg"])) for c in e["guard"])
                    ),
                )
                for e in data["edges"]
            )
            return BuchiAutomaton(
                int(data["n_states"]),
                tuple(int(s) for s in data["initial"]),
                frozenset(int(s) for s in data["accepting"]),
                edges,
                frozenset(data["aps"]),
            )
        except (KeyError, TypeError) as err:
            raise ValueError(f"not an automaton document: {err}") from err

    def to_dot(self, name: str = "nba") -> str:
        """Graphviz source: double circles for accepting states, an arrow into initial ones."""
        lines = [f"digraph {json.dumps(name)} {{", "  rankdir=LR;", "  node [shape=circle];"]
        for s in range(self.n_states):
            shape = "doublecircle" if s in self.accepting else "circle"
            lines.append(f'  {s} [shape={shape}, label="{s}"];')
        for i, s in enumerate(self.initial):
            lines.append(f'  init{i} [shape=point, label=""];')
            lines.append(f"  init{i} -> {s};")
        for e in self.edges:
            lines.append(f"  {e.source} -> {e.target} [label={json.dumps(str(e.guard))}];")
        lines.append("}")
        return "\n".join(lines) + "\n"

    def to_text(self) -> str:
        """A human-readable listing (used by ``secmarl ltl translate``)."""
        lines = [
            f"states: {self.n_states}",
            f"edges: {len(self.edges)}",
            f"aps: {', '.join(sorted(self.aps)) or '-'}",
            f"initial: {' '.join(map(str, self.initial)) or '-'}",
            f"accepting: {' '.join(map(str, sorted(self.accepting))) or '-'}",
        ]
        lines += [f"{e.source} -> {e.target} : {e.guard}" for e in self.edges]
        return "\n".join(lines) + "\n"
