"""Scenario files: the paper's setting (Sections 2.2 and 5) as a validated, frozen model.

A scenario is a TOML file (``format = "secmarl.scenario/1"``, see ``docs/scenario-format.md``)
of one of two kinds:

* *geometric*: a polytopic workspace partitioned into convex regions, agents with affine
  dynamics ``x' = A x + B u + b`` and an input box; transitions are found by the QP of
  :mod:`secmarl.abstraction.feasibility`;
* *abstract*: regions without geometry and explicit ``[[transitions]]`` (a finite WTS, e.g. the
  paper's Example 1).

:func:`load_scenario` reads a path or a packaged name (``"two_drones"`` is
``secmarl/envs/scenarios/two_drones.toml``) and returns a :class:`Scenario`; every problem in the
file is reported as a :class:`~secmarl.errors.ScenarioError` naming the file, the line (best
effort: ``tomllib`` gives none, so the line is found by scanning the text) and the field.

Examples
--------
>>> sc = load_scenario("example1")
>>> sc.kind, [r.name for r in sc.regions], sc.agents[0].secret == frozenset({"A", "B", "F"})
('abstract', ['A', 'F', 'B', 'E', 'C', 'D'], True)
>>> sc.region_index("E")
3
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import importlib.util
import os
import re
import tomllib
from pathlib import Path

from secmarl.errors import ScenarioError
from secmarl.scenario.fields import _Context
from secmarl.scenario.model import Scenario
from secmarl.scenario.parse import _parse

__all__ = [
    "load_scenario",
    "loads_scenario",
    "as_scenario",
    "packaged_scenarios",
    "packaged_path",
]


# ---------------------------------------------------------------------------------- loading
def _packaged_root() -> Path:
    """The folder of ``secmarl.envs.scenarios``, found without importing ``secmarl.envs``.

    Loading a scenario must not pull in the environment (PettingZoo, pymunk): the scenario
    stage sits below it in the pipeline.  ``find_spec`` of ``secmarl.envs`` imports only its
    parent ``secmarl``; the folder is the package's (``envs/`` in a checkout).
    """
    spec = importlib.util.find_spec("secmarl.envs")
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover
        return Path(str(importlib.resources.files("secmarl.envs.scenarios")))
    return Path(next(iter(spec.submodule_search_locations))) / "scenarios"


def packaged_scenarios() -> tuple[str, ...]:
    """Names of the scenarios shipped in ``secmarl.envs.scenarios``."""
    root = _packaged_root()
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


def packaged_path(name: str) -> Path | None:
    """The file of packaged scenario ``name`` (``"two_drones"`` or ``"two_drones.toml"``).

    ``None`` if there is no such packaged scenario; the working folder is never consulted.
    """
    if not name or "/" in name or os.sep in name or name.startswith("."):
        return None
    stem = name[:-5] if name.endswith(".toml") else name
    candidate = _packaged_root() / f"{stem}.toml"
    return candidate if candidate.is_file() else None


def _resolve(source: str | os.PathLike) -> Path:
    path = Path(source)
    if path.is_file():
        return path
    text = os.fspath(source)
    if "/" not in text and os.sep not in text:
        stem = text[:-5] if text.endswith(".toml") else text
        candidate = _packaged_root() / f"{stem}.toml"
        if candidate.is_file():
            return candidate
    known = ", ".join(packaged_scenarios())
    raise ScenarioError(
        f"no such scenario file or packaged scenario (packaged: {known})", file=text
    )


def as_scenario(source: Scenario | str | os.PathLike) -> Scenario:
    """``source`` itself if it is a :class:`Scenario`, else :func:`load_scenario` of it.

    Every public entry point that takes a scenario (``plan``, ``evaluate``, ``build_wts``,
    ``plan_trajectory``, ``diagnose``, ``verify``, the environment) accepts a path, a packaged
    name or a :class:`Scenario` through this function.

    Raises
    ------
    ScenarioError
        ``source`` is neither (the message names its type), or the file is invalid.
    """
    if isinstance(source, Scenario):
        return source
    if isinstance(source, str | os.PathLike):
        return load_scenario(source)
    raise ScenarioError(
        "expected a Scenario, a scenario file path or a packaged scenario name, got "
        f"{type(source).__name__}",
        field="scenario",
    )


def load_scenario(source: str | os.PathLike) -> Scenario:
    """Read and validate a scenario file or packaged scenario.

    Parameters
    ----------
    source
        A path to a TOML file, or the name of a packaged scenario (``"two_drones"``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Every problem of the file; the exception's ``errors`` attribute lists all problems
        found (the message is the first).
    """
    path = _resolve(source)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"cannot read the file: {err}", file=os.fspath(source)) from None
    sc = loads_scenario(text, source=os.fspath(source), path=path)
    return dataclasses.replace(sc, sha256=hashlib.sha256(raw).hexdigest())


def loads_scenario(text: str, *, source: str | None = None, path: Path | None = None) -> Scenario:
    """Validate a scenario given as TOML text (``source`` names it in error messages)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        m = re.search(r"line (\d+)", str(err))
        raise ScenarioError(
            f"invalid TOML: {err}", file=source, line=int(m.group(1)) if m else None
        ) from None
    except RecursionError:
        raise ScenarioError(
            "invalid TOML: arrays or tables nested too deeply", file=source
        ) from None
    except ValueError as err:  # an integer of more than 4300 digits
        raise ScenarioError(f"invalid TOML: {err}".split(";")[0], file=source) from None
    ctx = _Context(text, source)
    scenario = _parse(data, ctx, path)
    ctx.raise_if_any()
    assert scenario is not None
    return scenario
