"""Scenarios (paper Sections 2.2 and 5): the TOML model, loading, validation, generators.

* :mod:`secmarl.scenario.model` -- the frozen model: :class:`Scenario`, :class:`Region`,
  :class:`Agent`, :class:`Task`, :class:`Control`, :class:`TransitionSpec`;
* :mod:`secmarl.scenario.load` -- :func:`load_scenario` (a path or a packaged name),
  :func:`loads_scenario`, :func:`as_scenario`, the packaged scenarios;
* :mod:`secmarl.scenario.parse`, :mod:`~secmarl.scenario.fields`,
  :mod:`~secmarl.scenario.geometry`, :mod:`~secmarl.scenario.task`,
  :mod:`~secmarl.scenario.limits` -- validation, each problem reported with file, line and field;
* :mod:`secmarl.scenario.generate` -- grid scenarios of any size.

Examples
--------
>>> from secmarl.scenario import load_scenario
>>> sc = load_scenario("example1")
>>> sc.kind, len(sc.agents)
('abstract', 2)
"""

from typing import TYPE_CHECKING

from secmarl.util.lazy import exports

__all__ = [
    "FORMAT",
    "Region",
    "Agent",
    "TransitionSpec",
    "Task",
    "Control",
    "Scenario",
    "load_scenario",
    "loads_scenario",
    "as_scenario",
    "packaged_scenarios",
    "packaged_path",
    "task_problems",
    "unknown_propositions",
]

__getattr__, __dir__ = exports(
    __name__,
    {
        "as_scenario": "secmarl.scenario.load",
        "load_scenario": "secmarl.scenario.load",
        "loads_scenario": "secmarl.scenario.load",
        "packaged_path": "secmarl.scenario.load",
        "packaged_scenarios": "secmarl.scenario.load",
        "FORMAT": "secmarl.scenario.model",
        "Agent": "secmarl.scenario.model",
        "Control": "secmarl.scenario.model",
        "Region": "secmarl.scenario.model",
        "Scenario": "secmarl.scenario.model",
        "Task": "secmarl.scenario.model",
        "TransitionSpec": "secmarl.scenario.model",
        "task_problems": "secmarl.scenario.task",
        "unknown_propositions": "secmarl.scenario.task",
    },
)

if TYPE_CHECKING:  # the names as static tools see them; loaded on first use at run time
    from secmarl.scenario.load import (
        as_scenario,
        load_scenario,
        loads_scenario,
        packaged_path,
        packaged_scenarios,
    )
    from secmarl.scenario.model import (
        FORMAT,
        Agent,
        Control,
        Region,
        Scenario,
        Task,
        TransitionSpec,
    )
    from secmarl.scenario.task import task_problems, unknown_propositions
