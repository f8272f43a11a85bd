"""Guards as bitsets over the letters (for the simulation reduction).

A guard of the translator is a DNF of cubes ``(pos, neg)`` over proposition bitmasks
(:mod:`secmarl.ltl.reduce`).  Deciding "the cube ``c`` implies the union of the guards ``G1 ..
Gk``" symbolically (:func:`~secmarl.ltl.reduce.covers`) costs a Shannon expansion per question;
the direct simulation asks it for every pair of states and every edge.  An :class:`Alphabet`
maps a cube, once, to the set of letters satisfying it as a Python ``int`` bitset (bit ``i`` =
the letter whose ``j``-th proposition holds iff bit ``j`` of ``i`` is set), so that implication
is ``c & ~(g1 | ... | gk) == 0`` and a union is an ``|``: exact, and one machine-word operation
per 64 letters.  A cube's set is the ``&`` of one precomputed pattern per literal.

This enumerates ``2^k`` letters for the ``k`` propositions the automaton's cubes mention, so
:func:`alphabet` declines (returns ``None``) past :data:`MAX_LETTER_VARS` propositions, and the
caller keeps the symbolic covers there.  (Twelve propositions are the sequencing tasks of three
agents with four steps, or six agents with two.  The automata with more propositions that fit
the simulation step's budget are small and sparse, e.g. ``G F p1 & ... & G F p16``, and there
the symbolic covers were about 2x faster than 1-8 KB letter sets; on large dense automata the
letter sets win at any size: docs/ltl.md, docs/performance.md.)

Examples
--------
>>> ab = alphabet([(0b01, 0), (0b10, 0), (0, 0b11)])  # a, b, !a & !b
>>> a, b, none = ab.cube(0b01, 0), ab.cube(0b10, 0), ab.cube(0, 0b11)
>>> ab.full == a | b | none, a & none, ab.cube(0b11, 0) == a & b
(True, 0, True)
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["Alphabet", "alphabet", "MAX_LETTER_VARS"]

MAX_LETTER_VARS = 12
"""Propositions up to which :func:`alphabet` builds letter sets (``2^12`` bits = 512 bytes)."""

CubeM = tuple[int, int]


class Alphabet:
    """Letter sets of cubes ``(pos, neg)`` over ``size`` letters; see the module doc.

    Attributes
    ----------
    full
        The set of all letters (``true``).
    size
        The number of letters (``2^k``).
    """

    __slots__ = ("full", "size", "_masks", "_cache")

    def __init__(self, size: int, masks: dict[int, int]) -> None:
        self.size = size
        self.full = (1 << size) - 1
        self._masks = masks  # proposition bit -> the letters where it holds
        self._cache: dict[CubeM, int] = {}

    def cube(self, pos: int, neg: int) -> int:
        """The letters of the cube ``pos & !neg`` (contradictory cubes: ``0``)."""
        key = (pos, neg)
        got = self._cache.get(key)
        if got is not None:
            return got
        bits = 0 if pos & neg else self.full
        m = 0 if pos & neg else pos | neg
        while m:
            low = m & -m
            bits &= self._masks[low] if pos & low else ~self._masks[low]
            m ^= low
        self._cache[key] = bits
        return bits

    def guard(self, cubes: Iterable[CubeM]) -> int:
        """The letters of the DNF ``cubes``."""
        bits = 0
        for p, n in cubes:
            bits |= self.cube(p, n)
        return bits


def _letter_masks(var_bits: list[int]) -> tuple[int, dict[int, int]]:
    """Letters ``0 .. 2^k - 1`` (bit ``i`` = the ``i``-th proposition); per proposition the
    letters where it holds."""
    k = len(var_bits)
    size = 1 << k
    masks = {}
    for i, bit in enumerate(var_bits):
        half = 1 << i
        m = ((1 << half) - 1) << half  # one period: 2^i letters without, 2^i with
        length = 2 * half
        while length < size:
            m |= m << length
            length *= 2
        masks[bit] = m
    return size, masks


def alphabet(cubes: Iterable[CubeM]) -> Alphabet | None:
    """The :class:`Alphabet` of the propositions of ``cubes`` (``None``: more than
    :data:`MAX_LETTER_VARS` of them)."""
    used = 0
    for p, n in cubes:
        if not p & n:
            used |= p | n
    var_bits = []
    while used:
        low = used & -used
        var_bits.append(low)
        used ^= low
    if len(var_bits) > MAX_LETTER_VARS:
        return None
    size, masks = _letter_masks(var_bits)
    return Alphabet(size, masks)
