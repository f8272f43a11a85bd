"""Language-preserving reductions of automata whose guards are bitmask cubes.

* :func:`blake` - the Blake canonical form (all prime implicants) of a DNF; two DNFs denote
  the same Boolean function iff their Blake forms are equal, which makes the bisimulation
  signatures below exact.
* :func:`minimal_cover` - the Blake form with redundant cubes removed (the printed guard).
* :func:`bisimulation_quotient` - coarsest bisimulation (partition refinement), for the GBA
  (acceptance marks on transitions) and the BA (acceptance on states).
* :func:`trim` - keeps states that are reachable and from which an accepting cycle is
  reachable (all other states accept nothing).
* :func:`simulation_reduce` - direct simulation (Somenzi-Bloem, Etessami-Holzmann): merge
  simulation-equivalent states, and drop a transition to ``t1`` when the same source has, for
  the same letters, a transition to a state strictly simulating ``t1`` ("little brothers").
  The relation (:func:`direct_simulation`) and the little-brother test work on guards as
  bitsets over the letters (:mod:`secmarl.ltl.alphabet`) up to twelve propositions, and on
  symbolic covers beyond; both give the same relation.

Cubes are ``(pos, neg)`` integer masks over proposition indices.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

from secmarl.ltl.alphabet import Alphabet, alphabet
from secmarl.ltl.automaton import strongly_connected_components
from secmarl.ltl.work import clock

__all__ = [
    "blake",
    "minimal_cover",
    "covers",
    "bisimulation_quotient",
    "trim",
    "simulation_reduce",
]

CubeM = tuple[int, int]


def _absorb(cubes: set[CubeM]) -> set[CubeM]:
    out = set()
    for p, n in sorted(cubes, key=lambda c: (c[0].bit_count() + c[1].bit_count(), c)):
        if not any(qp & ~p == 0 and qn & ~n == 0 for qp, qn in out):
            out.add((p, n))
    return out


def blake(cubes) -> tuple[CubeM, ...]:
    """All prime implicants of the DNF ``cubes`` (iterated consensus), sorted."""
    return _blake(frozenset(cubes))


@lru_cache(maxsize=1 << 16)
def _blake(cubes: frozenset[CubeM]) -> tuple[CubeM, ...]:
    cur = _absorb({(p, n) for p, n in cubes if p & n == 0})
    if (0, 0) in cur:
        return ((0, 0),)
    changed = True
    while changed:
        clock("guards", len(cur), "cubes")
        changed = False
        items = sorted(cur)
        new = set()
        for i, (p1, n1) in enumerate(items):
            if i & 63 == 0:
                clock("guards", len(items), "cubes")
            for p2, n2 in items[i + 1 :]:
                clash = (p1 & n2) | (n1 & p2)
                if clash and clash & (clash - 1) == 0:
                    p, n = (p1 | p2) & ~clash, (n1 | n2) & ~clash
                    if p & n == 0 and not any(qp & ~p == 0 and qn & ~n == 0 for qp, qn in cur):
                        new.add((p, n))
        if new:
            cur = _absorb(cur | new)
            changed = True
    return tuple(sorted(cur))


def covers(cubes, p: int, n: int) -> bool:
    """Whether the cube ``(p, n)`` implies the DNF ``cubes`` (Shannon expansion).

    Iterative, with unit propagation: a live one-literal cube ``v`` covers the branch ``v``, so
    only ``!v`` is explored (a disjunction of ``k`` literals costs ``O(k^2)``, not a ``k``-deep
    recursion).
    """
    stack = [(p, n, list(cubes))]
    while stack:
        p, n, cs = stack.pop()
        while True:
            live = [(cp, cn) for cp, cn in cs if cp & n == 0 and cn & p == 0]
            if not live:
                return False
            covered = False
            up = un = free = 0
            for cp, cn in live:
                rp, rn = cp & ~p, cn & ~n
                if rp == 0 and rn == 0:
                    covered = True
                    break
                if (rp | rn) & ((rp | rn) - 1) == 0:  # one literal left: a unit
                    up |= rp
                    un |= rn
                free |= rp | rn
            if covered or up & un:
                break
            if up | un:
                p, n, cs = p | un, n | up, live  # the unit's own branch is covered
                continue
            v = free & -free
            stack.append((p, n | v, live))
            p, cs = p | v, live
    return True


def minimal_cover(cubes) -> tuple[CubeM, ...]:
    """An irredundant DNF of the same function (prime cubes, each needed)."""
    primes = list(blake(cubes))
    # drop the most specific redundant primes first
    primes.sort(key=lambda c: (-(c[0].bit_count() + c[1].bit_count()), c))
    keep = list(primes)
    for k, c in enumerate(primes):
        if k & 15 == 0:
            clock("guards", len(primes), "cubes")
        rest = [d for d in keep if d != c]
        if rest and covers(rest, *c):
            keep = rest
    return tuple(sorted(keep))


# an automaton here: trans[s] = [(pos, neg, target, tag)], initial states, state labels


def _relabel(keys: list) -> list[int]:
    ids: dict = {}
    return [ids.setdefault(k, len(ids)) for k in keys]


def bisimulation_quotient(trans, initial, label):
    """Quotient by the coarsest bisimulation respecting ``label`` (states) and tags (edges).

    Returns ``(trans, initial, label, cls)`` with ``cls[s]`` the new state of old state ``s``.
    """
    n = len(trans)
    cls = _relabel(list(label))
    count = max(cls, default=-1) + 1
    while True:
        clock("bisimulation", n)
        sigs = []
        for s in range(n):
            groups: dict[tuple[int, int], list[CubeM]] = {}
            for p, q, t, tag in trans[s]:
                groups.setdefault((cls[t], tag), []).append((p, q))
            sigs.append((cls[s], frozenset((k, blake(v)) for k, v in groups.items())))
        new = _relabel(sigs)
        new_count = max(new, default=-1) + 1
        cls = new
        if new_count == count:
            break
        count = new_count
    rep: dict[int, int] = {}
    for s in range(n):
        rep.setdefault(cls[s], s)
    out_trans = []
    out_label = []
    for c in range(count):
        s = rep[c]
        merged: dict[tuple[int, int], list[CubeM]] = {}
        for p, q, t, tag in trans[s]:
            merged.setdefault((cls[t], tag), []).append((p, q))
        out_trans.append([(p, q, t, tag) for (t, tag), cs in merged.items() for p, q in blake(cs)])
        out_label.append(label[s])
    out_initial = list(dict.fromkeys(cls[s] for s in initial))
    return out_trans, out_initial, out_label, cls


def trim(trans, initial, accepting: set[int]):
    """Keep reachable states that can reach an accepting cycle; renumber in BFS order.

    Returns ``(trans, initial, accepting)``; an empty language gives zero states.
    """
    n = len(trans)
    succ = [sorted({t for _, _, t, *_ in trans[s]}) for s in range(n)]
    on_cycle = [False] * n
    for comp in strongly_connected_components(n, succ.__getitem__):
        if len(comp) > 1 or comp[0] in succ[comp[0]]:
            for s in comp:
                on_cycle[s] = True
    pred: list[list[int]] = [[] for _ in range(n)]
    for s in range(n):
        for t in succ[s]:
            pred[t].append(s)
    live = [False] * n
    queue = deque(s for s in range(n) if s in accepting and on_cycle[s])
    for s in queue:
        live[s] = True
    while queue:
        t = queue.popleft()
        for s in pred[t]:
            if not live[s]:
                live[s] = True
                queue.append(s)
    order: dict[int, int] = {}
    queue = deque(s for s in initial if live[s])
    for s in queue:
        order.setdefault(s, len(order))
    while queue:
        s = queue.popleft()
        for t in succ[s]:
            if live[t] and t not in order:
                order[t] = len(order)
                queue.append(t)
    new_trans: list = [None] * len(order)
    for s, i in order.items():
        new_trans[i] = [(p, q, order[t], *rest) for p, q, t, *rest in trans[s] if t in order]
    new_init = [order[s] for s in dict.fromkeys(initial) if s in order]
    new_acc = {order[s] for s in accepting if s in order}
    return new_trans, new_init, new_acc


def _guards(trans_s) -> dict[int, list[CubeM]]:
    g: dict[int, list[CubeM]] = {}
    for p, q, t, *_ in trans_s:
        g.setdefault(t, []).append((p, q))
    return g


def direct_simulation(trans, accepting: set[int]) -> list[set[int]]:
    """``sim[q]`` = the states that directly simulate ``q`` (reflexive).

    Greatest fixpoint: ``r`` simulates ``q`` iff ``q`` accepting implies ``r`` accepting, and
    every edge ``q -c-> t`` is matched, for every letter of ``c``, by edges of ``r`` into states
    simulating ``t``. Guards are bitsets over the letters (:mod:`secmarl.ltl.alphabet`), so
    matching an edge is one ``&`` against the union of ``r``'s guards into ``sim[t]``, and that
    union is cached per ``(r, sim[t] & succ(r))``: states with equal simulator sets share it.
    The relation starts from the pairs that pass the one-step tests (acceptance, the letters
    each state reads, the letters leading to accepting states), checked once per group of states
    with equal tests; a removed pair re-queues only the pairs of predecessors whose answer can
    use it, and each state's edges are tried in the order that last refuted a pair. ``O(n m)``
    bitset operations for ``n`` states and ``m`` transitions, instead of a symbolic
    :func:`covers` per pair and edge (``O(m^2)``). Past
    :data:`~secmarl.ltl.alphabet.MAX_LETTER_VARS` propositions the symbolic fixpoint
    :func:`_direct_simulation_reference` is used.
    """
    return _simulation(trans, accepting)[0]


def _simulation(trans, accepting: set[int]) -> tuple[list[set[int]], Alphabet | None]:
    ab = alphabet(c[:2] for ts in trans for c in ts)
    if ab is None:
        return _direct_simulation_reference(trans, accepting), None
    sim = _simulation_bits(trans, accepting, ab)
    return [set(_members(bits)) for bits in sim], ab


def _members(bits: int):
    while bits:
        low = bits & -bits
        yield low.bit_length() - 1
        bits ^= low


def _simulation_bits(trans, accepting: set[int], ab: Alphabet) -> list[int]:
    """:func:`direct_simulation` on letter bitsets; ``sim[q]`` as a bitset over states."""
    n = len(trans)
    succ: list[list[tuple[int, int]]] = []
    pred = [0] * n  # bitset of the predecessors of each state
    pred_of: list[list[int]] = [[] for _ in range(n)]
    for s in range(n):
        g: dict[int, int] = {}
        for p, m, t, *_ in trans[s]:
            g[t] = g.get(t, 0) | ab.cube(p, m)
        edges = [(t, bits) for t, bits in g.items() if bits]
        succ.append(edges)
        for t, _ in edges:
            if not pred[t] >> s & 1:
                pred[t] |= 1 << s
                pred_of[t].append(s)
    acc_bits = 0
    for s in accepting:
        acc_bits |= 1 << s
    # one-step tests, once per group of states with the same (acceptance, letters read,
    # letters into accepting states): r passes for q iff each of q's sets is within r's
    groups: dict[tuple[bool, int, int], int] = {}
    for s in range(n):
        dom = acc_dom = 0
        for t, bits in succ[s]:
            dom |= bits
            if acc_bits >> t & 1:
                acc_dom |= bits
        key = (s in accepting, dom, acc_dom)
        groups[key] = groups.get(key, 0) | 1 << s
    sim = [0] * n
    for (qa, qd, qx), qs in groups.items():
        allowed = 0
        for (ra, rd, rx), rs in groups.items():
            if (ra or not qa) and qd & ~rd == 0 and qx & ~rx == 0:
                allowed |= rs
        for q in _members(qs):
            sim[q] = allowed
    succ_bits = [0] * n
    for s in range(n):
        for t, _ in succ[s]:
            succ_bits[s] |= 1 << t
    cache: dict[tuple[int, int], int] = {}
    cache_limit = max(1024, (64 << 20) // (ab.size // 8 + 100))  # about 64 MB of letter sets

    def answer(r: int, sim_t: int) -> int:  # r's letters into states simulating t
        key = (r, sim_t & succ_bits[r])
        got = cache.get(key)
        if got is None:
            got = 0
            for u, bits in succ[r]:
                if sim_t >> u & 1:
                    got |= bits
            cache[key] = got
        return got

    def ok(q: int, r: int) -> bool:
        edges = succ[q]
        for i, (t, bits) in enumerate(edges):
            if bits & ~answer(r, sim[t]):
                if i:  # move the failing edge to the front: other r tend to fail on it too
                    edges.insert(0, edges.pop(i))
                return False
        return True

    # dirty[q]: the simulators of q to (re)check; a state is queued while it has some
    dirty = [sim[q] & ~(1 << q) for q in range(n)]
    queue = deque(q for q in range(n) if dirty[q])
    queued = [bool(d) for d in dirty]
    steps = 0
    while queue:
        q = queue.popleft()
        queued[q] = False
        check, dirty[q] = dirty[q] & sim[q], 0
        lost = 0
        for r in _members(check):
            steps += 1
            if steps & 1023 == 0:
                clock("simulation", n)
                if len(cache) > cache_limit:
                    cache.clear()
            if not ok(q, r):
                sim[q] &= ~(1 << r)
                lost |= pred[r]
        if not lost:
            continue
        for q2 in pred_of[q]:  # (q2, r2) may have answered q2 -> q by r2 -> r
            add = sim[q2] & lost & ~(1 << q2)
            if add:
                dirty[q2] |= add
                if not queued[q2]:
                    queued[q2] = True
                    queue.append(q2)
    return sim


def _direct_simulation_reference(trans, accepting: set[int]) -> list[set[int]]:
    """The symbolic fixpoint of :func:`direct_simulation` (one :func:`covers` per pair and
    edge): the fallback past MAX_LETTER_VARS propositions, and the tests' reference."""
    n = len(trans)
    guards = [list(_guards(trans[s]).items()) for s in range(n)]
    preds: list[set[int]] = [set() for _ in range(n)]
    for s in range(n):
        for t, _ in guards[s]:
            preds[t].add(s)
    sim = [{r for r in range(n) if q not in accepting or r in accepting} for q in range(n)]

    def ok(q: int, r: int) -> bool:
        for t, cubes in guards[q]:
            sim_t = sim[t]
            answer = [c for t2, cs in guards[r] if t2 in sim_t for c in cs]
            if not answer:
                return False
            for p, m in cubes:
                if not covers(answer, p, m):
                    return False
        return True

    work = deque((q, r) for q in range(n) for r in sim[q] if r != q)
    queued = set(work)
    steps = 0
    while work:
        steps += 1
        if steps & 255 == 0:
            clock("simulation", n)
        q, r = pair = work.popleft()
        queued.discard(pair)
        if r not in sim[q] or ok(q, r):
            continue
        sim[q].discard(r)
        for q2 in preds[q]:  # (q2, r2) may have relied on (q, r)
            for r2 in preds[r]:
                if r2 != q2 and r2 in sim[q2] and (q2, r2) not in queued:
                    queued.add((q2, r2))
                    work.append((q2, r2))
    return sim


def simulation_reduce(
    trans, initial, accepting: set[int], max_states: int = 200, max_transitions: int = 2500
):
    """Merge direct-simulation-equivalent states and prune little brothers (see module doc).

    ``trans[s]`` lists ``(pos, neg, target)``.  Returns ``(trans, initial, accepting)``.
    """
    n = len(trans)
    if n == 0 or n > max_states or sum(len(ts) for ts in trans) > max_transitions:  # budget
        return trans, initial, accepting
    sim, ab = _simulation(trans, accepting)
    # 1. quotient by simulation equivalence
    cls = list(range(n))
    for q in range(n):
        for r in range(q):
            if cls[r] == r and r in sim[q] and q in sim[r]:
                cls[q] = r
                break
    reps = sorted(set(cls))
    renum = {r: i for i, r in enumerate(reps)}
    merged = []
    for r in reps:
        g: dict[int, list[CubeM]] = {}
        for p, q, t in trans[r]:
            g.setdefault(renum[cls[t]], []).append((p, q))
        merged.append(g)
    m = len(reps)
    acc = {renum[cls[s]] for s in accepting if cls[s] == s}
    init = list(dict.fromkeys(renum[cls[s]] for s in initial))
    rsim = [{renum[cls[r]] for r in sim[reps[i]]} for i in range(m)]

    def strictly(a: int, b: int) -> bool:  # b strictly simulates a
        return b in rsim[a] and a not in rsim[b]

    # 2. little brothers: drop cubes to t1 covered by the guard to a strict simulator t2
    out = []
    for s in range(m):
        g = merged[s]
        new_g: dict[int, list[CubeM]] = {}
        for t1, cubes in g.items():
            bigger = [c for t2, cs in g.items() if strictly(t1, t2) for c in cs]
            if not bigger:
                keep = cubes
            elif ab is None:
                keep = [c for c in cubes if not covers(bigger, *c)]
            else:
                big = ab.guard(bigger)
                keep = [c for c in cubes if ab.cube(*c) & ~big]
            if keep:
                new_g[t1] = keep
        out.append([(p, q, t) for t, cs in new_g.items() for p, q in cs])
    # 3. initial states simulated strictly by another initial state
    init = [i for i in init if not any(strictly(i, j) for j in init if j != i)]
    return out, init, acc
