"""``secmarl ltl``: translate LTL formulas to Büchi automata and check lasso words.

``secmarl ltl translate FORMULA [--backend builtin|spot] [--max-states N] [--timeout SECONDS]
[--dot | --json]`` prints the automaton (states, edges with guards, accepting states), or exits 2
naming the stage and size reached when the automaton would exceed the state budget or the time
limit; ``secmarl ltl check FORMULA
--word W [--method automaton|direct]`` prints ``satisfied`` (exit 0) or ``violated`` (exit 1)
for the lasso word ``W`` in Spot's syntax (``'a; b; cycle{c}'``).  Bad formulas or words exit
with code 2.
"""

from __future__ import annotations

import argparse
import json

from secmarl.cli._args import positive_float, positive_int
from secmarl.ltl import accepts_lasso, evaluate_lasso, parse, parse_word, translate
from secmarl.ltl.backends import BACKENDS
from secmarl.ltl.gba import TRANSITIONS_PER_STATE
from secmarl.ltl.translate import DEFAULT_MAX_STATES

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``ltl`` sub-command and its ``translate`` / ``check`` actions."""
    p = subparsers.add_parser(
        "ltl",
        help="translate LTL to Büchi automata, check lasso words",
        description="LTL tools: translation to a Büchi automaton and lasso-word checking.",
    )
    sub = p.add_subparsers(dest="ltl_command", metavar="ACTION")
    sub.required = True

    t = sub.add_parser(
        "translate",
        help="print the Büchi automaton of a formula",
        description="Translate an LTL formula (Spot syntax) to a Büchi automaton and print it "
        "(text, --dot Graphviz or --json).",
    )
    t.add_argument("formula", metavar="FORMULA", help="LTL formula in Spot's syntax")
    t.add_argument(
        "--backend",
        choices=sorted(BACKENDS),
        default="builtin",
        help="translator: the built-in LTL2BA-style one (default) or Spot",
    )
    t.add_argument(
        "--max-states",
        type=positive_int,
        default=DEFAULT_MAX_STATES,
        metavar="N",
        help=f"state budget (default {DEFAULT_MAX_STATES}; the built-in translator also stops "
        f"past {TRANSITIONS_PER_STATE}*N transitions): beyond it, exit 2 with the stage and "
        "size reached",
    )
    _add_timeout(t)
    fmt = t.add_mutually_exclusive_group()
    fmt.add_argument("--dot", action="store_true", help="Graphviz output")
    fmt.add_argument("--json", action="store_true", help="JSON output")
    t.set_defaults(func=_translate)

    c = sub.add_parser(
        "check",
        help="does a lasso word satisfy a formula?",
        description="Check whether a lasso word (prefix, then the cycle forever) satisfies an "
        "LTL formula.",
    )
    c.add_argument("formula", metavar="FORMULA", help="LTL formula in Spot's syntax")
    c.add_argument(
        "--word",
        required=True,
        help="lasso word in Spot's syntax, e.g. 'a & !b; b; cycle{c}' (unmentioned "
        "propositions are false)",
    )
    c.add_argument(
        "--method",
        choices=("automaton", "direct"),
        default="automaton",
        help="automaton acceptance (default) or direct evaluation of the semantics",
    )
    c.add_argument(
        "--backend",
        choices=sorted(BACKENDS),
        default="builtin",
        help="translator: builtin (default) or spot (needs Spot's Python bindings)",
    )
    _add_timeout(c)
    c.set_defaults(func=_check)


def _add_timeout(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--timeout",
        type=positive_float,
        default=None,
        metavar="SECONDS",
        help="stop with exit 2 once the translation has run SECONDS seconds (default: no "
        "limit; the built-in translator reads the clock between its steps)",
    )


def _translate(args: argparse.Namespace) -> int:
    formula = parse(args.formula, field="FORMULA")
    with _time_limit(args.timeout):
        aut = translate(formula, backend=args.backend, max_states=args.max_states)
    if args.dot:
        print(aut.to_dot(), end="")
    elif args.json:
        doc = {"formula": str(formula), "backend": args.backend, **aut.to_json()}
        print(json.dumps(doc, indent=2))
    else:
        print(f"formula: {formula}")
        print(aut.to_text(), end="")
    return 0


def _check(args: argparse.Namespace) -> int:
    formula = parse(args.formula, field="FORMULA")
    prefix, cycle = parse_word(args.word, field="--word")
    if args.method == "direct":
        ok = evaluate_lasso(formula, prefix, cycle)
    else:
        with _time_limit(args.timeout):
            aut = translate(formula, backend=args.backend)
        ok = accepts_lasso(aut, prefix, cycle)
    print("satisfied" if ok else "violated")
    return 0 if ok else 1


def _time_limit(timeout: float | None):
    """The translation's clock (``--timeout``): a budget scope with no state limit of its own."""
    from secmarl.util.budget import Budget, budget_scope

    return budget_scope(Budget(timeout=timeout))
