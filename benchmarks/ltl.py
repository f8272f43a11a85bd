"""Benchmark the built-in LTL -> NBA translator on standard formula lists.

Lists: Etessami and Holzmann (CONCUR'00, 12 formulas), Somenzi and Bloem (CAV'00, 27
formulas) - both as distributed with Spot's ``genltl --eh-patterns / --sb-patterns`` - the
secmarl case study, and families whose minimal Büchi automaton size is known (Cichoń, Czubak and
Jasiński, DepCoS'09: ``GF p1 & ... & GF pn`` needs n+1 states, ``F p1 & ... & F pn`` needs 2^n).

For each formula: states, edges (source/target pairs), transitions (cubes), the median
translation time over ``--repeat`` uncached runs, ``min`` the known minimal size where there is
one, and ``plain`` the states/edges of the bare Gastin-Oddoux construction (VWAA, GBA,
degeneralization, none of the extra reductions) for comparison.  With Spot importable, Spot's
``"BA"`` sizes are printed alongside.

Run: ``python benchmarks/ltl.py [--repeat 5] [--list eh,sb,case,families]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from secmarl.ltl import nnf, parse, simplify, spot_available, translate
from secmarl.ltl.gba import build_gba, degeneralize
from secmarl.ltl.reduce import _blake
from secmarl.ltl.translate import _translate_cached
from secmarl.ltl.vwaa import build_vwaa

EH = [
    "p0 U (p1 & G p2)",
    "p0 U (p1 & X (p2 U p3))",
    "p0 U (p1 & X (p2 & F (p3 & X F (p4 & X F (p5 & X F p6)))))",
    "F (p0 & X G p1)",
    "F (p0 & X (p1 & X F p2))",
    "F (p0 & X (p1 U p2))",
    "F G p0 | G F p1",
    "G (p0 -> (p1 U p2))",
    "G (p0 & X F (p1 & X F (p2 & X F p3)))",
    "G F p0 & G F p1 & G F p2 & G F p3 & G F p4",
    "(p0 U (p1 U p2)) | (p1 U (p2 U p0)) | (p2 U (p0 U p1))",
    "G (p0 -> (p1 U (G p2 | G p3)))",
]

SB = [
    "p0 U p1",
    "p0 U (p1 U p2)",
    "!(p0 U (p1 U p2))",
    "G F p0 -> G F p1",
    "F p0 U G p1",
    "G p0 U p1",
    "!(F F p0 <-> F p1)",
    "!(G F p0 -> G F p1)",
    "!(G F p0 <-> G F p1)",
    "p0 R (p0 | p1)",
    "(X p0 U X p1) | !X (p0 U p1)",
    "(X p0 U p1) | !X (p0 U (p0 & p1))",
    "G (p0 -> F p1) & ((X p0 U p1) | !X (p0 U (p0 & p1)))",
    "G (p0 -> F p1) & ((X p0 U X p1) | !X (p0 U p1))",
    "G (p0 -> F p1)",
    "!G (p0 -> X (p1 R p2))",
    "!(F G p0 | F G p1)",
    "G (F p0 & F p1)",
    "F p0 & F !p0",
    "(X p1 & p2) R X (((p3 U p0) R p2) U (p3 R p2))",
    "(G (p1 | G F p0) & G (p2 | G F !p0)) | G p1 | G p2",
    "(G (p1 | F G p0) & G (p2 | F G !p0)) | G p1 | G p2",
    "!((G (p1 | G F p0) & G (p2 | G F !p0)) | G p1 | G p2)",
    "!((G (p1 | F G p0) & G (p2 | F G !p0)) | G p1 | G p2)",
    "G (p1 | X G p0) & G (p2 | X G !p0)",
    "G (p1 | (X p0 & X !p0))",
    "(p0 U p0) | (p1 U p0)",
]

CASE = ["G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs"]


def families() -> list[tuple[str, int | None]]:
    out: list[tuple[str, int | None]] = []
    for n in range(1, 6):
        out.append((" & ".join(f"G F p{i}" for i in range(1, n + 1)), n + 1))
    for n in range(1, 5):
        out.append((" & ".join(f"F p{i}" for i in range(1, n + 1)), 2**n))
    # Cichoń et al. report LTL2BA 25 states, Spot (2009) 31 states, minimum 16
    out.append(("F (p1 & F (p2 & F p3)) & F (q1 & F (q2 & F q3))", 16))
    return out


def plain_size(text: str) -> tuple[int, int]:
    """Size after Gastin-Oddoux steps only (VWAA, GBA, degeneralization; no extra reductions)."""
    f = parse(text)
    aps = tuple(sorted(f.aps))
    gba = build_gba(build_vwaa(simplify(nnf(f)), aps))
    trans, _, _ = degeneralize([list(t) for t in gba.trans], list(gba.initial), gba.n_acc)
    return len(trans), sum(len({t for *_, t in ts}) for ts in trans)


def measure(text: str, repeat: int) -> tuple[int, int, int, float]:
    f = parse(text)
    times = []
    for _ in range(repeat):
        _blake.cache_clear()
        t0 = time.perf_counter()
        aut = _translate_cached.__wrapped__(f)
        times.append(time.perf_counter() - t0)
    cubes = sum(len(e.guard.cubes) for e in aut.edges)
    return aut.n_states, len(aut.edges), cubes, statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--list", default="eh,sb,case,families")
    args = p.parse_args(argv)
    chosen = set(args.list.split(","))
    rows: list[tuple[str, str, int | None]] = []
    if "eh" in chosen:
        rows += [(f"eh{i}", t, None) for i, t in enumerate(EH, 1)]
    if "sb" in chosen:
        rows += [(f"sb{i}", t, None) for i, t in enumerate(SB, 1)]
    if "case" in chosen:
        rows += [("case", t, None) for t in CASE]
    if "families" in chosen:
        rows += [(f"fam{i}", t, m) for i, (t, m) in enumerate(families(), 1)]
    with_spot = spot_available()
    head = f"{'id':6} {'states':>6} {'edges':>6} {'cubes':>6} {'ms':>8} {'min':>4} {'plain':>9}"
    print(head + ("  spot(st/ed)" if with_spot else "") + "  formula")
    total_t = 0.0
    tot_s = tot_e = 0
    for name, text, minimal in rows:
        s, e, c, t = measure(text, args.repeat)
        total_t += t
        tot_s += s
        tot_e += e
        ps, pe = plain_size(text)
        line = f"{name:6} {s:6d} {e:6d} {c:6d} {t * 1e3:8.2f} {minimal or '':>4} {ps:4d}/{pe:<4d}"
        if with_spot:
            sp = translate(text, backend="spot")
            line += f"  {sp.n_states:4d}/{len(sp.edges):<6d}"
        print(f"{line}  {text}")
    print(
        f"total: {len(rows)} formulas, {tot_s} states, {tot_e} edges, {total_t:.3f} s (median sum)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
