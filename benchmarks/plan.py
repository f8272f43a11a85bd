"""Benchmark: Algorithm 1 as written (``paper``) against the fast planner, side by side.

Every case is planned by both algorithms in the same run, each in a child process limited in
memory (``--memory`` GB, ``RLIMIT_AS``) and CPU time (``--timeout`` CPU seconds,
``RLIMIT_CPU``; the wall-clock guard is ten times it).  Each planner gets a freshly loaded
scenario, so the per-agent QPs of the abstraction are solved inside the timed call; ``paper``
additionally solves one centralized QP per transition of the secure graph.  Printed per case:
CPU seconds of the planner call (``time.process_time`` in the child) and their QP share (the
planner's stage times are wall seconds: their share of the call's wall time applied to its CPU
time), the child's peak resident memory, product states explored, whether the optimal costs
agree, and the ratios paper / fast of the CPU time all-in and without the QP share.  Progress
goes to stderr (one line per case when it is not a terminal; ``--no-progress`` silences it),
and the run ends with a one-line verdict.

Usage::

    python benchmarks/plan.py                  # case study + default grids, paper timeout 600 s
    python benchmarks/plan.py --timeout 60 --cases two_drones grid:2x4x4
    python benchmarks/plan.py --baseline paper-noqp   # Algorithm 1 without its QPs
    python benchmarks/plan.py --fast-only      # skip the baseline

A grid case is ``grid:AxRxC`` (``A`` agents on an ``R x C`` grid, :mod:`secmarl.scenario.generate`,
task ``G F goal_k`` for every agent) or ``grid:AxRxC:TASK`` with ``TASK`` one of ``gf`` (the
same), ``seq2`` (``G F (goal_k & F home_k)``), ``seq3`` (``G F (goal_k & F (mid_k & F
home_k))``; ``A`` non-secret unlabelled cells, the last ones in the generator's order, get the
label ``mid``), ``seq4`` (``G F (goal_k & F (mid_k & F (far_k & F home_k)))``; the ``A`` free
cells before those get ``far``) and ``swap`` (agents ``2i-1`` and ``2i`` alternate: ``G F
(goal_i & home_j) & G F (home_i & goal_j)`` with ``j = i + 1``; an odd last agent ``G F
goal_k``).  A third part ``:sN`` sets the number of secret regions (``n_secret=N`` of
:func:`secmarl.scenario.generate.grid_scenario_text`), e.g. ``grid:8x4x8:gf:s12``.

``--baseline monolithic`` runs the fast planner twice, each in a child process with the memory
limit: with the per-agent product automaton (:mod:`secmarl.plan.task_automaton`,
``split=True``) and with
the single monolithic translation of the formula, and prints a Markdown table of CPU seconds
(the planner call, translation and QPs included; ``--timeout`` is then a CPU-time limit per run,
the wall-clock limit is ten times it), peak resident memory of the child, product states and
optimal cost, with the command, date and machine::

    python benchmarks/plan.py --baseline monolithic --timeout 300 --memory 6 \
        --cases two_drones grid:8x2x8 grid:4x5x5:seq2

``--baseline kernels`` (issue 17) runs three configurations of the fast planner, each in a
child process with the same limits: ``compiled`` (the default: C++ kernel, terminal-cost bound,
``split="auto"``), ``python`` (the same search in the Python reference kernel) and ``legacy``
(the planner before issue 17's kernel: Python kernel, plain bound, the old ``split="auto"``
rule), with the ratios of their CPU times::

    python benchmarks/plan.py --baseline kernels --timeout 120 --memory 6 \
        --cases two_drones grid:8x2x8 grid:6x4x6:seq2 grid:4x5x5:seq3
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, progress, run_limited, verdict  # noqa: E402

DEFAULT_CASES = (
    "two_drones",
    "grid:2x2x4",
    "grid:2x3x4",
    "grid:2x4x4",
    "grid:3x3x3",
    "grid:3x4x4",
    "grid:3x5x5",
    "grid:4x2x4",
    "grid:4x4x4",
)


TASKS = {
    "gf": "G F goal_{k}",
    "seq2": "G F (goal_{k} & F home_{k})",
    "seq3": "G F (goal_{k} & F (mid_{k} & F home_{k}))",
    "seq4": "G F (goal_{k} & F (mid_{k} & F (far_{k} & F home_{k})))",
    "swap": "G F (goal_{i} & home_{j}) & G F (home_{i} & goal_{j})",
}


def _with_task(text: str, agents: int, task: str) -> str:
    """A generated grid scenario's text with the task family ``task`` (see the module doc)."""
    import re

    blocks = text.split("\n\n")
    if task in ("seq3", "seq4"):
        free = [
            i
            for i, b in enumerate(blocks)
            if b.startswith("[[regions]]") and "labels = []" in b and "secret = false" in b
        ]
        for i in free[-agents:]:
            blocks[i] = blocks[i].replace("labels = []", 'labels = ["mid"]')
        if task == "seq4":
            for i in free[-2 * agents : -agents]:
                blocks[i] = blocks[i].replace("labels = []", 'labels = ["far"]')
    if task == "swap":  # agents 2i-1 and 2i swap goal and home; an odd last one: G F goal
        parts = [
            TASKS["swap"].format(i=k, j=k + 1) if k + 1 <= agents else f"G F goal_{k}"
            for k in range(1, agents + 1, 2)
        ]
        ltl = " & ".join(parts)
    else:
        ltl = " & ".join(TASKS[task].format(k=k + 1) for k in range(agents))
    return re.sub(r'(?m)^ltl = ".*"$', f'ltl = "{ltl}"', "\n\n".join(blocks))


def _scenario(case: str):
    if case.startswith("grid:"):
        from secmarl.scenario import loads_scenario
        from secmarl.scenario.generate import grid_scenario, grid_scenario_text

        spec, _, task = case[5:].partition(":")
        task, _, secrets = task.partition(":")
        agents, rows, cols = (int(v) for v in spec.split("x"))
        kw = {"seed": 0}
        if secrets:  # ":sN": N secret regions (grid_scenario_text's n_secret)
            kw["n_secret"] = int(secrets.removeprefix("s"))
        if task in ("", "gf"):
            return grid_scenario(rows, cols, agents, **kw)
        text = _with_task(grid_scenario_text(rows, cols, agents, **kw), agents, task)
        return loads_scenario(text, source=case)
    from secmarl.scenario import load_scenario

    return load_scenario(case)


def _run(case: str, algorithm: str, security: str | None) -> dict:
    """``algorithm``: fast, paper, or paper-noqp (Algorithm 1's product and search only, on the
    already built abstraction: no centralized QPs)."""
    from secmarl.errors import NoPlanError
    from secmarl.plan import plan

    sc = _scenario(case)  # fresh object: the abstraction's QPs are solved in the timed call
    t = time.perf_counter()
    cpu = time.process_time()
    try:
        if algorithm == "fast-mono":  # one monolithic automaton for the task
            from secmarl.ltl import translate

            p = plan(sc, security=security, automaton=translate(sc.task.ltl))
        elif (
            algorithm == "fast-split"
        ):  # the per-agent product automaton (secmarl.plan.task_automaton)
            from secmarl.plan.task_automaton import task_automaton

            p = plan(sc, security=security, automaton=task_automaton(sc.task.ltl, split=True))
        elif algorithm == "paper-noqp":
            from secmarl.abstraction import build_wts

            wts = build_wts(sc)
            t = time.perf_counter()
            cpu = time.process_time()
            p = plan(
                None,
                algorithm="paper",
                security=security or sc.task.security,
                wts=wts,
                automaton=_automaton(sc),
                beta=sc.task.beta,
            )
        else:
            p = plan(sc, algorithm=algorithm, security=security)
    except NoPlanError as err:
        return {
            "ok": False,
            "why": f"no plan ({err.stage})",
            "total": time.perf_counter() - t,
            "cpu": time.process_time() - cpu,
        }
    s = p.stats
    return {
        "ok": True,
        "cost": p.cost,
        "total": time.perf_counter() - t,
        "cpu": time.process_time() - cpu,
        "qp": s.seconds["qp"],
        "product": s.seconds["product"] + s.seconds.get("ltl", 0.0),
        "search": s.seconds["search"],
        "states": s.product_states,
        "edges": s.product_edges,
        "qps": s.qps,
        "agents": len(sc.agents),
        "regions": len(sc.regions),
        "security": p.security,
    }


def _legacy_automaton(text: str):
    """The task automaton as ``split="auto"`` chose it before issue 17's kernel: the per-agent
    product when the classes' automata multiply to more than 16 states and some conjunct is
    not a plain ``G F b`` / ``F b`` / ``G b`` / ``b``, else the monolithic translation."""
    from secmarl.ltl import parse, translate
    from secmarl.plan.task_automaton import ProductAutomaton, _flatten, prune, split_task

    f = parse(text)
    classes = split_task(f)
    if len(classes) == 1:
        return translate(f)

    def simple(g) -> bool:
        return (
            g.is_boolean
            or (g.op in ("F", "G") and g.args[0].is_boolean)
            or (g.op == "G" and g.args[0].op == "F" and g.args[0].args[0].is_boolean)
        )

    parts = [prune(translate(c)) for c in classes]
    if all(simple(g) for g in _flatten(f)) or math.prod(a.n_states for a in parts) <= 16:
        return translate(f)
    return ProductAutomaton(parts, classes)


KERNEL_CONFIGS = {
    # name: (automaton, kernel, bound)
    "compiled": ("auto", "compiled", "cycle"),
    "python": ("auto", "python", "cycle"),
    "legacy": ("legacy", "python", "plain"),
    # the kernels alone on large searches: both with the plain bound
    "compiled-plain": ("auto", "compiled", "plain"),
    "python-plain": ("auto", "python", "plain"),
}


def _run_config(case: str, config: str, security: str | None) -> dict:
    """One fast-planner configuration of :data:`KERNEL_CONFIGS`; CPU time includes the
    abstraction's QPs and the LTL translation."""
    from secmarl.abstraction import build_wts
    from secmarl.plan.astar import solve_fast
    from secmarl.plan.task_automaton import task_automaton

    which, kernel, bound = KERNEL_CONFIGS[config]
    sc = _scenario(case)
    t = time.perf_counter()
    cpu = time.process_time()
    wts = build_wts(sc)
    text = sc.task.ltl
    aut = task_automaton(text) if which == "auto" else _legacy_automaton(text)
    res = solve_fast(
        wts, aut, security or sc.task.security, sc.task.beta, kernel=kernel, bound=bound
    )
    if isinstance(res, tuple):
        return {"ok": False, "why": f"no plan ({res[0]})", "total": time.perf_counter() - t}
    return {
        "ok": True,
        "cost": res.cost,
        "total": time.perf_counter() - t,
        "cpu": time.process_time() - cpu,
        "states": res.states,
        "nodes": res.nodes,
        "automaton": f"{type(aut).__name__}({aut.n_states})",
    }


def _automaton(sc):
    from secmarl.plan.task_automaton import task_automaton

    return task_automaton(sc.task.ltl)


def _measure(case: str, algorithm: str, security: str | None) -> dict:
    """One run in the limited child (:func:`_bench.run_limited`)."""
    if algorithm in KERNEL_CONFIGS:
        return _run_config(case, algorithm, security)
    return _run(case, algorithm, security)


def _run_with_timeout(
    case: str,
    algorithm: str,
    security: str | None,
    timeout: float,
    memory_gb: float = 4.0,
    cpu_limit: float | None = None,
) -> dict:
    """Run in a child process limited to ``memory_gb`` and ``cpu_limit`` CPU seconds (default:
    ``timeout``); over a limit: ``{"ok": False, "why": ...}``."""
    limit = timeout if cpu_limit is None else cpu_limit
    return run_limited(_measure, case, algorithm, security, cpu_limit=limit, memory_gb=memory_gb)


def _qp_cpu(r: dict) -> float:
    """The QP share of a run's CPU time (the planner's stage times are wall seconds: their
    share of the run's wall time, applied to its CPU time)."""
    return r["cpu"] * min(1.0, r["qp"] / max(r["total"], 1e-9))


def _fmt_row(case: str, f: dict, p: dict | None, limit: float) -> str:
    def secs(r):
        if not r.get("ok"):
            return f"{r.get('why', '-'):>34}"
        return f"{r['cpu']:8.2f} {_qp_cpu(r):7.2f} {r.get('peak_mb', 0):7.0f} {r['states']:9}"

    size = f"{f.get('agents', '?')}x{f.get('regions', '?')}"
    cols = [f"{case:<16}", f"{size:>6}", secs(f)]
    if p is not None:
        cols += [secs(p)]
        if p.get("ok") and f.get("ok"):
            ratio = p["cpu"] / max(f["cpu"], 1e-9)
            r_search = (p["cpu"] - _qp_cpu(p)) / max(f["cpu"] - _qp_cpu(f), 1e-9)
            same = "yes" if math.isclose(p["cost"], f["cost"], rel_tol=1e-7) else "NO"
            cols += [f"{ratio:8.1f}", f"{r_search:8.1f}", f"{same:>5}"]
        elif f.get("ok") and str(p.get("why", "")).startswith("CPU >"):
            cols += [f"{'>' + format(limit / max(f['cpu'], 1e-9), '.0f'):>8}"]
    return " ".join(cols)


def _limits(args) -> str:
    return f"limits {args.memory:g} GB, {args.timeout:g} CPU s"


def _compare_automata(args) -> int:
    """Per-agent product automaton vs one monolithic automaton, each in a child process."""
    print(header("benchmarks/plan.py", None, "CPU seconds"))
    print(f"and peak resident memory of a child process per run ({_limits(args)}).\n")
    print(
        "| case | agents x regions | per-agent product: CPU s | peak MB | states | J "
        "| monolithic: CPU s | peak MB | states | J | CPU ratio |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    sys.stdout.flush()

    def cols(r: dict) -> list[str]:
        if not r.get("ok"):
            return [r.get("why", "-"), "", "", ""]
        return [f"{r['cpu']:.2f}", f"{r['peak_mb']:.0f}", f"{r['states']:,}", f"{r['cost']:.4f}"]

    bar = progress("plan.py monolithic", 2 * len(args.cases), args, unit="runs")
    finished = 0
    for case in args.cases:
        new, old = (
            _run_with_timeout(case, a, args.security, args.timeout, args.memory)
            for a in ("fast-split", "fast-mono")
        )
        bar.advance(2)
        finished += new.get("ok", False) + old.get("ok", False)
        sc = _scenario(case)
        size = f"{len(sc.agents)} x {len(sc.regions)}"
        ratio = ""
        if new.get("ok") and old.get("ok"):
            ratio = f"{old['cpu'] / max(new['cpu'], 1e-9):.1f}x"
        elif new.get("ok"):
            ratio = "> " + format(args.timeout / max(new["cpu"], 1e-9), ".1f") + "x"
        print("| " + " | ".join([case, size, *cols(new), *cols(old), ratio]) + " |")
        sys.stdout.flush()
    bar.close()
    verdict(None, f"{finished} of {2 * len(args.cases)} runs finished within the limits")
    return 0


def _compare_kernels(args) -> int:
    """The compiled kernel against the Python kernel and the planner before issue 17."""
    print(header("benchmarks/plan.py", None, "CPU seconds"))
    print(
        "(QPs and LTL translation included) and peak resident memory of a child process per run"
        f" ({_limits(args)}).\n"
    )
    names = args.configs
    head = ["case", "agents x regions"]
    for n in names:
        head += [f"{n}: CPU s", "peak MB", "states"]
    others = names[1:]  # ratios against the first configuration
    head += ["J (all equal)"] + [f"{n} / {names[0]}" for n in others]
    print("| " + " | ".join(head) + " |")
    print("|---|---|" + "---:|" * (3 * len(names) + 1 + len(others)))
    sys.stdout.flush()
    bar = progress("plan.py kernels", len(names) * len(args.cases), args, unit="runs")
    differ = []
    finished = 0
    for case in args.cases:
        runs = {}
        for n in names:
            runs[n] = _run_with_timeout(case, n, args.security, args.timeout, args.memory)
            bar.advance()
        sc = _scenario(case)
        row = [case, f"{len(sc.agents)} x {len(sc.regions)}"]
        for n in names:
            r = runs[n]
            if r.get("ok"):
                finished += 1
                row += [f"{r['cpu']:.2f}", f"{r['peak_mb']:.0f}", f"{r['states']:,}"]
            else:
                row += [r.get("why", "-"), "", ""]
        costs = {round(r["cost"], 6) for r in runs.values() if r.get("ok")}
        if len(costs) > 1:
            differ.append(case)
        row.append(
            " / ".join(f"{c:.4f}" for c in sorted(costs)) + ("" if len(costs) < 2 else " (differ)")
        )
        base = runs[names[0]]
        for n in others:
            r = runs[n]
            if base.get("ok") and r.get("ok"):
                row.append(f"{r['cpu'] / max(base['cpu'], 1e-9):.1f}x")
            elif base.get("ok"):
                row.append("> " + format(args.timeout / max(base["cpu"], 1e-9), ".0f") + "x")
            else:
                row.append("")
        print("| " + " | ".join(row) + " |")
        sys.stdout.flush()
    bar.close()
    total = len(names) * len(args.cases)
    detail = f"{finished} of {total} runs finished within the limits"
    if differ:
        detail += "; optimal costs DIFFER on " + ", ".join(differ)
    else:
        detail += "; equal optimal costs wherever two runs finished"
    verdict(None if not differ else False, detail)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="*", default=list(DEFAULT_CASES))
    ap.add_argument("--security", default=None, help="override the scenarios' security")
    ap.add_argument(
        "--timeout", type=float, default=600.0, help="CPU-second limit of every child run"
    )
    ap.add_argument(
        "--baseline",
        choices=("paper", "paper-noqp", "monolithic", "kernels", "none"),
        default="paper",
        help="paper: Algorithm 1 with its centralized QPs; paper-noqp: its product and search "
        "only (on the per-agent abstraction); monolithic: the fast planner with one monolithic "
        "task automaton (today's path) against the per-agent automata, CPU time and peak "
        "memory, both in child processes; kernels: the compiled kernel, the Python kernel and the "
        "planner before issue 17 (Python kernel, plain bound, its automaton choice), CPU time "
        "and peak memory in child processes; none: fast only",
    )
    ap.add_argument("--fast-only", action="store_true", help="same as --baseline none")
    ap.add_argument("--memory", type=float, default=4.0, help="memory limit per child (GB)")
    ap.add_argument(
        "--configs",
        nargs="+",
        choices=list(KERNEL_CONFIGS),
        default=["compiled", "python", "legacy"],
        help="configurations of --baseline kernels (default: compiled python legacy); CPU "
        "ratios are against the first",
    )
    add_progress_flag(ap)
    args = ap.parse_args(argv)
    baseline = "none" if args.fast_only else args.baseline
    if baseline == "monolithic":
        return _compare_automata(args)
    if baseline == "kernels":
        return _compare_kernels(args)
    print("# " + header("benchmarks/plan.py", argv, "CPU seconds").replace("\n", "\n# "))
    print(
        f"# each run in a child process ({_limits(args)}); qp = the QP share of its CPU time;"
        " MB = its peak resident memory"
    )
    head = f"{'case':<16} {'AxR':>6} {'fast: CPU':>8} {'qp':>7} {'MB':>7} {'states':>9}"
    if baseline != "none":
        head += (
            f" {baseline + ': CPU':>8} {'qp':>7} {'MB':>7} {'states':>9}"
            f" {'all-in':>8} {'search':>8} {'same':>5}"
        )
    print(head)
    sys.stdout.flush()
    bar = progress("plan.py", len(args.cases), args)
    same = fast_ok = True
    ratios = []
    for case in args.cases:
        f = _run_with_timeout(case, "fast", args.security, args.timeout, args.memory)
        p = None
        if baseline != "none":
            p = _run_with_timeout(case, baseline, args.security, args.timeout, args.memory)
        bar.advance()
        print(_fmt_row(case, f, p, args.timeout))
        sys.stdout.flush()
        fast_ok &= bool(f.get("ok"))
        if p is not None and p.get("ok") and f.get("ok"):
            same &= math.isclose(p["cost"], f["cost"], rel_tol=1e-7)
            ratios.append(p["cpu"] / max(f["cpu"], 1e-9))
    bar.close()
    detail = "every fast run finished" if fast_ok else "some fast run did NOT finish"
    if baseline != "none":
        detail += "; equal optima" if same else "; optima DIFFER"
        if ratios:
            detail += f"; {baseline} / fast CPU {min(ratios):.0f}x to {max(ratios):.0f}x"
    verdict(fast_ok and same, detail)
    return 0 if fast_ok and same else 1


if __name__ == "__main__":
    sys.exit(main())
