"""How to plan: the options of :func:`secmarl.plan.plan` as one small frozen object.

:class:`PlanOptions` carries every choice that is not an input (the scenario, its WTSs and the
task automaton are inputs, :mod:`secmarl.plan.inputs`): the security kind, the algorithm, the
objective, the copy and crossing models, the search kernel, ``beta`` and whether to diagnose a
missing plan.  The keyword API of :func:`secmarl.plan.plan` builds one and hands it down; the
layers below read the fields they need instead of threading a dozen keyword arguments.

Examples
--------
>>> opts = PlanOptions(security="AB", crossing="any-order")
>>> opts.type_a, opts.type_b, opts.kernel
(True, True, 'auto')
>>> PlanOptions(security="C").check_args()
Traceback (most recent call last):
    ...
secmarl.errors.InputError: security: must be one of none, A, B, AB, not 'C'
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from secmarl.errors import ArgumentTypeError, InputError
from secmarl.security.credible import COPY_MODES
from secmarl.security.crossing import CROSSINGS
from secmarl.security.twin import SECURITY_KINDS

if TYPE_CHECKING:
    from secmarl.scenario import Scenario

__all__ = ["PlanOptions", "ALGORITHMS", "OBJECTIVES", "KERNELS", "check_beta"]

ALGORITHMS = ("fast", "paper")
OBJECTIVES = ("lasso", "run")
KERNELS = ("auto", "compiled", "python")


def _short(value: object) -> str:
    """``repr`` of a value for messages, cut short."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _one_of(value: object, allowed: tuple[str, ...], field: str) -> None:
    if not isinstance(value, str):  # also keeps arrays out of the `in` below
        raise ArgumentTypeError(
            f"must be one of {', '.join(allowed)} (a str), not {type(value).__name__} "
            f"{_short(value)}",
            field=field,
        )
    if value not in allowed:
        raise InputError(f"must be one of {', '.join(allowed)}, not {value!r}", field=field)


def check_beta(beta: object) -> float:
    """``beta`` as a float: a real number (not a bool, not a string) in ``[0, 1]``.

    :class:`~secmarl.errors.ArgumentTypeError` for a wrong type, else
    :class:`~secmarl.errors.InputError` outside ``[0, 1]`` (NaN included); compared before any
    conversion, so a huge integer is refused rather than overflowing.
    """
    if isinstance(beta, bool) or not isinstance(beta, numbers.Real):
        raise ArgumentTypeError(
            f"must be a number in [0, 1], not {type(beta).__name__} {_short(beta)}", field="beta"
        )
    if not (0 <= beta <= 1):  # also False for NaN
        raise InputError(f"must be in [0, 1], not {_short(beta)}", field="beta")
    return float(beta)


@dataclass(frozen=True)
class PlanOptions:
    """The options of one planning run (see :func:`secmarl.plan.plan` for each field).

    ``security`` and ``beta`` may be ``None`` (the scenario's ``task.security`` and
    ``task.beta``) until :meth:`with_defaults` fills them in; ``ltl`` is the task formula when
    there is no scenario (credible copies need it).
    """

    security: str | None = None
    algorithm: str = "fast"
    beta: float | None = None
    objective: str = "lasso"
    copies: str = "paper"
    crossing: str = "synchronous"
    kernel: str = "auto"
    ltl: str | None = None
    diagnose: bool = True

    def with_defaults(self, scenario: Scenario | None) -> PlanOptions:
        """These options with ``security`` and ``beta`` taken from ``scenario.task`` where unset
        (an :class:`~secmarl.errors.InputError` when unset and there is no scenario)."""
        security, beta = self.security, self.beta
        if security is None:
            if scenario is None:
                raise InputError("give a scenario or an explicit security", field="security")
            security = scenario.task.security
        if beta is None:
            if scenario is None:
                raise InputError("give a scenario or an explicit beta", field="beta")
            beta = scenario.task.beta
        return replace(self, security=security, beta=check_beta(beta))

    @property
    def type_a(self) -> bool:
        """Whether Type-A security (Def. 5) is required."""
        return self.security in ("A", "AB")

    @property
    def type_b(self) -> bool:
        """Whether Type-B security (Def. 6) is required."""
        return self.security in ("B", "AB")

    def check_args(self) -> None:
        """The checks shared by planning and evaluation: objective, security, algorithm, beta."""
        _one_of(self.objective, OBJECTIVES, "objective")
        _one_of(self.security, SECURITY_KINDS, "security")
        _one_of(self.algorithm, ALGORITHMS, "algorithm")
        if self.beta is None:
            raise InputError("must be in [0, 1], not None", field="beta")
        check_beta(self.beta)

    def check(self) -> None:
        """Every check of a planning run (:class:`~secmarl.errors.InputError` naming the field),
        in the order :func:`secmarl.plan.plan` has always applied them."""
        self.check_args()
        if not isinstance(self.diagnose, bool):
            raise ArgumentTypeError(
                f"must be True or False, not {type(self.diagnose).__name__}", field="diagnose"
            )
        if self.ltl is not None and not isinstance(self.ltl, str):
            raise ArgumentTypeError(
                f"must be an LTL formula (a str) or None, not {type(self.ltl).__name__}",
                field="ltl",
            )
        if self.objective == "run" and self.algorithm != "fast":
            raise InputError("objective 'run' needs the fast algorithm", field="algorithm")
        _one_of(self.crossing, CROSSINGS, "crossing")
        _one_of(self.kernel, KERNELS, "kernel")
        if self.kernel == "compiled":
            from secmarl.plan.kernel_compiled import _MISSING, AVAILABLE

            if not AVAILABLE:
                raise InputError(f"{_MISSING}; use kernel 'python' or 'auto'", field="kernel")
        if self.crossing != "synchronous" and (
            self.algorithm != "fast" or self.objective != "lasso"
        ):
            raise InputError(
                "crossing 'any-order' needs the fast algorithm and objective 'lasso'",
                field="crossing",
            )
        _one_of(self.copies, COPY_MODES, "copies")
        if self.copies == "task-safe" and self.algorithm != "fast":
            raise InputError("copies 'task-safe' needs the fast algorithm", field="algorithm")
