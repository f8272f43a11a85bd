"""Security (paper Definitions 5-10): what the intruder may not learn, as constructions.

* :mod:`secmarl.security.type_b` -- Type-B (Defs. 6, 10): :func:`is_type_b`, the Type-B gWTS;
* :mod:`secmarl.security.twin` -- Type-A (Defs. 5, 8, 9): the Twin-gWTS and the Secure
  Twin-gWTS, :func:`secure_system` for a security kind;
* :mod:`secmarl.security.credible` -- credible copies (``copies="task-safe"``): copies that
  keep the task's invariants;
* :mod:`secmarl.security.crossing` -- crossing orders (``crossing="any-order"``): steps secure
  for every order in which the agents cross.

A new security notion goes here as one module that defines the secure system (the states and
moves the planner may use); ``docs/architecture.md`` says what else to touch.
"""

from typing import TYPE_CHECKING

from secmarl.util.lazy import exports

__all__ = [
    "SECURITY_KINDS",
    "is_type_b",
    "type_b_wts",
    "TwinState",
    "TwinWTS",
    "twin_wts",
    "secure_twin",
    "secure_system",
    "initial_problem",
    "COPY_MODES",
    "safe_regions",
    "credible_copy",
    "CROSSINGS",
    "step_is_robust",
]

__getattr__, __dir__ = exports(
    __name__,
    {
        "COPY_MODES": "secmarl.security.credible",
        "credible_copy": "secmarl.security.credible",
        "safe_regions": "secmarl.security.credible",
        "CROSSINGS": "secmarl.security.crossing",
        "step_is_robust": "secmarl.security.crossing",
        "SECURITY_KINDS": "secmarl.security.twin",
        "TwinState": "secmarl.security.twin",
        "TwinWTS": "secmarl.security.twin",
        "initial_problem": "secmarl.security.twin",
        "secure_system": "secmarl.security.twin",
        "secure_twin": "secmarl.security.twin",
        "twin_wts": "secmarl.security.twin",
        "is_type_b": "secmarl.security.type_b",
        "type_b_wts": "secmarl.security.type_b",
    },
)

if TYPE_CHECKING:  # the names as static tools see them; loaded on first use at run time
    from secmarl.security.credible import COPY_MODES, credible_copy, safe_regions
    from secmarl.security.crossing import CROSSINGS, step_is_robust
    from secmarl.security.twin import (
        SECURITY_KINDS,
        TwinState,
        TwinWTS,
        initial_problem,
        secure_system,
        secure_twin,
        twin_wts,
    )
    from secmarl.security.type_b import is_type_b, type_b_wts
