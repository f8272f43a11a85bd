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
import errno
import hashlib
import importlib.resources
import importlib.util
import os
import re
import tomllib
from pathlib import Path

from secmarl.errors import ScenarioError, ScenarioTypeError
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

    ``None`` if there is no such packaged scenario (also for a name no file can have: too long,
    a NUL character, not a string); the working folder is never consulted.
    """
    if not isinstance(name, str) or not name or "/" in name or os.sep in name:
        return None
    if name.startswith(".") or "\0" in name:
        return None
    stem = name[:-5] if name.endswith(".toml") else name
    candidate = _packaged_root() / f"{stem}.toml"
    try:
        return candidate if candidate.is_file() else None
    except (OSError, ValueError):  # e.g. ENAMETOOLONG: no packaged scenario has that name
        return None


#: Longest source text echoed whole in a message (a 5000-character name is cut).
_SHOWN = 120


def _shown(text: str) -> str:
    """``text`` for messages: cut in the middle when longer than :data:`_SHOWN` characters."""
    if not text.isprintable():  # a NUL or a newline would break the one-line message
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if len(text) <= _SHOWN:
        return text
    return f"{text[:60]}...{text[-40:]} ({len(text)} characters)"


def _is_file(path: Path, shown: str) -> bool:
    """``path.is_file()``, with the names the file system refuses as a :class:`ScenarioError`."""
    try:
        return path.is_file()
    except ValueError:  # an embedded NUL character
        raise ScenarioError(
            "not a usable file name (it contains a NUL character)", file=shown
        ) from None
    except OSError as err:
        if err.errno == errno.ENAMETOOLONG:
            raise ScenarioError(
                "no such scenario: the name is too long for the file system (at most 255 "
                "bytes a name, 4096 a path)",
                file=shown,
            ) from None
        raise ScenarioError(f"cannot read the file: {err.strerror or err}", file=shown) from None


def _source_text(source: object, argument: str = "source") -> str:
    """``source`` as a path string; a :class:`~secmarl.errors.ScenarioTypeError` otherwise."""
    if isinstance(source, os.PathLike):
        text = os.fspath(source)
        if isinstance(text, str):
            return text
    elif isinstance(source, str):
        return source
    raise ScenarioTypeError(
        "expected a scenario file path or a packaged scenario name (str or os.PathLike), "
        f"got {type(source).__name__}",
        field=argument,
    )


def _resolve(source: str | os.PathLike) -> Path:
    text = _source_text(source)
    shown = _shown(text)
    if not text:
        raise ScenarioError(
            "is empty: give a scenario file path or a packaged name", field="source"
        )
    path = Path(text)
    if _is_file(path, shown):
        return path
    if "/" not in text and os.sep not in text:
        packaged = packaged_path(text)
        if packaged is not None:
            return packaged
    known = ", ".join(packaged_scenarios())
    raise ScenarioError(
        f"no such scenario file or packaged scenario (packaged: {known})", file=shown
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
    raise ScenarioTypeError(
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
    ScenarioTypeError
        ``source`` is neither a ``str`` nor an ``os.PathLike`` (also a ``TypeError``).
    ScenarioError
        Every problem of the file; the exception's ``errors`` attribute lists all problems
        found (the message is the first).  A name no file can have (longer than the file
        system allows, a NUL character) is reported as such, cut short in the message.
    """
    path = _resolve(source)
    shown = _shown(_source_text(source))
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"cannot read the file: {err}", file=shown) from None
    sc = loads_scenario(text, source=shown, path=path)
    return dataclasses.replace(sc, sha256=hashlib.sha256(raw).hexdigest())


def loads_scenario(text: str, *, source: str | None = None, path: Path | None = None) -> Scenario:
    """Validate a scenario given as TOML text (``source`` names it in error messages).

    Raises
    ------
    ScenarioTypeError
        ``text`` is not a ``str`` (bytes must be decoded first), ``source`` is neither a
        ``str`` nor ``None``, or ``path`` neither a path nor ``None``.
    ScenarioError
        Every problem of the text, as :func:`load_scenario`.
    """
    if not isinstance(text, str):
        hint = " (decode bytes first, e.g. data.decode('utf-8'))" if isinstance(text, bytes) else ""
        raise ScenarioTypeError(
            f"expected the scenario's TOML text as a str, got {type(text).__name__}{hint}",
            field="text",
        )
    if source is not None and not isinstance(source, str):
        raise ScenarioTypeError(
            f"expected a str naming the text in messages, or None, got {type(source).__name__}",
            field="source",
        )
    if path is not None:
        if not isinstance(path, os.PathLike | str) or not isinstance(os.fspath(path), str):
            raise ScenarioTypeError(
                f"expected a path or None, got {type(path).__name__}", field="path"
            )
        path = Path(path)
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
