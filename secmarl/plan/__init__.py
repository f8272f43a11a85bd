"""Optimal secure plans (paper Sections 4.3-4.4, Algorithm 1).

* :mod:`secmarl.plan.api` -- :func:`plan`, the public entry point (keyword options);
* :mod:`secmarl.plan.options` -- :class:`PlanOptions`, the options as one frozen object;
* :mod:`secmarl.plan.inputs` -- the inputs resolved (WTSs, automaton, security, beta);
* :mod:`secmarl.plan.solve` -- one planning run: the options dispatched to a search;
* :mod:`secmarl.plan.result` -- :class:`Plan`, :class:`PlanStats`, :class:`Evaluation`,
  :func:`lasso_costs`, :func:`run_split`;
* :mod:`secmarl.plan.evaluation` -- :func:`evaluate`: the cost of a given lasso;
* :mod:`secmarl.plan.diagnosis` -- why there is no plan (relaxation none -> B -> A);
* the searches, by algorithm: :mod:`~secmarl.plan.algorithm1` (Algorithm 1 as written, over the
  explicit :mod:`~secmarl.plan.product`), :mod:`~secmarl.plan.astar` (the fast A* product
  search over :mod:`~secmarl.plan.product_model`, bounded by :mod:`~secmarl.plan.bounds`, run
  by :mod:`~secmarl.plan.kernel_python` or the C++ :mod:`~secmarl.plan.kernel_compiled`),
  :mod:`~secmarl.plan.any_order` (robust steps), :mod:`~secmarl.plan.run_objective`
  (``objective="run"``), and :mod:`~secmarl.plan.task_automaton` (per-agent task automata).
"""

from typing import TYPE_CHECKING

from secmarl.util.lazy import exports

__all__ = [
    "Plan",
    "PlanStats",
    "PlanOptions",
    "Evaluation",
    "Diagnosis",
    "plan",
    "evaluate",
    "diagnose",
    "lasso_costs",
    "run_split",
    "ALGORITHMS",
    "OBJECTIVES",
    "KERNELS",
]

__getattr__, __dir__ = exports(
    __name__,
    {
        "plan": "secmarl.plan.api",
        "Diagnosis": "secmarl.plan.diagnosis",
        "diagnose": "secmarl.plan.diagnosis",
        "evaluate": "secmarl.plan.evaluation",
        "ALGORITHMS": "secmarl.plan.options",
        "KERNELS": "secmarl.plan.options",
        "OBJECTIVES": "secmarl.plan.options",
        "PlanOptions": "secmarl.plan.options",
        "Evaluation": "secmarl.plan.result",
        "Plan": "secmarl.plan.result",
        "PlanStats": "secmarl.plan.result",
        "lasso_costs": "secmarl.plan.result",
        "run_split": "secmarl.plan.result",
    },
)

if TYPE_CHECKING:  # the names as static tools see them; loaded on first use at run time
    from secmarl.plan.api import plan
    from secmarl.plan.diagnosis import Diagnosis, diagnose
    from secmarl.plan.evaluation import evaluate
    from secmarl.plan.options import ALGORITHMS, KERNELS, OBJECTIVES, PlanOptions
    from secmarl.plan.result import Evaluation, Plan, PlanStats, lasso_costs, run_split
