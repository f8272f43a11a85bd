"""Parsing a scenario's TOML tables into the model, every problem reported with its field.

:func:`_parse` walks the tables of a ``secmarl.scenario/1`` document (top level, regions, task,
control, transitions, agents), records each problem on a :class:`~secmarl.scenario.fields._Context`
(file, line, field) and returns the :class:`~secmarl.scenario.model.Scenario`, or ``None`` when a
problem was found.  Private: :func:`secmarl.scenario.loads_scenario` is the entry point.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from secmarl.geometry import Partition
from secmarl.ltl.labels import is_agent_suffixed
from secmarl.scenario.fields import (
    _Abort,
    _Context,
    _g,
    _get,
    _number,
    _polytope,
    _show,
    _string,
    _string_list,
    _table,
    _text,
    _unknown,
    _valid_label,
)
from secmarl.scenario.geometry import (
    _check_partition,
    _parse_dynamics,
)
from secmarl.scenario.limits import (
    MAX_GAMMA,
    MAX_HORIZON,
    MAX_STEPS,
    check_dynamics_limits,
)
from secmarl.scenario.model import (
    CONTROL_DEFAULTS,
    FORMAT,
    SECURITY_KINDS,
    WEIGHT_KINDS,
    Agent,
    Control,
    FrozenMap,
    Region,
    Scenario,
    Task,
    TransitionSpec,
)
from secmarl.scenario.task import check_task

__all__: list[str] = []  # private: secmarl.scenario.loads_scenario is the entry point


# ---------------------------------------------------------------------------------- parse
_TOP = {
    "format",
    "name",
    "kind",
    "description",
    "workspace",
    "regions",
    "agents",
    "transitions",
    "dynamics",
    "task",
    "control",
}
_REGION = {
    "name",
    "vertices",
    "halfspaces",
    "bounds",
    "labels",
    "observation",
    "secret",
    "description",
}
_AGENT = {
    "name",
    "initial",
    "secret",
    "observation",
    "A",
    "B",
    "b",
    "u_min",
    "u_max",
    "transitions",
    "description",
}
_DYN = {"A", "B", "b", "u_min", "u_max"}


def _parse(data: dict, ctx: _Context, path: Path | None) -> Scenario | None:
    _unknown(ctx, data, "", _TOP)
    _text(ctx, data, "")
    fmt = data.get("format")
    if fmt != FORMAT:
        ctx.error(
            "format",
            f"must be {FORMAT!r}, got {_show(fmt)}"
            if fmt is not None
            else f"is required: add format = {FORMAT!r}",
        )
    name = data.get("name", path.stem if path is not None else "scenario")
    if not isinstance(name, str) or not name:
        ctx.error("name", f"must be a non-empty string, got {_show(name)}")
        name = "scenario"
    kind = data.get("kind", "geometric" if "workspace" in data else "abstract")
    if not isinstance(kind, str) or kind not in ("geometric", "abstract"):
        ctx.error("kind", f"must be 'geometric' or 'abstract', got {_show(kind)}")
        kind = "geometric" if "workspace" in data else "abstract"
    geometric = kind == "geometric"
    if geometric and "workspace" not in data:
        ctx.error("workspace", "a geometric scenario needs a [workspace] table")
    if not geometric:
        for key in ("workspace", "dynamics"):
            if key in data:
                ctx.error(
                    key,
                    f"an abstract scenario has no [{key}] (remove it or set kind = 'geometric')",
                )

    workspace = None
    if geometric and "workspace" in data:
        try:
            ws = _table(ctx, data, "workspace", "workspace", {"bounds", "halfspaces"})
            workspace = _polytope(ctx, ws, "workspace", None, ("halfspaces", "bounds"))
        except _Abort:
            pass
    dim = workspace.dim if workspace is not None else None

    regions = _parse_regions(ctx, data, geometric, dim)
    names = {r.name for r in regions} if regions is not None else None
    task = _parse_task(ctx, data)
    control = _parse_control(ctx, data)
    transitions = _parse_transitions(ctx, data.get("transitions", []), "transitions", names)
    if geometric and "transitions" in data:
        ctx.error(
            "transitions",
            "a geometric scenario's transitions come from the QP; "
            "[[transitions]] is for abstract scenarios",
        )
    agents = _parse_agents(ctx, data, geometric, dim, regions, bool(transitions))
    if geometric and agents is not None and not ctx.errors:
        check_dynamics_limits(ctx, data["agents"], agents, control, dim)
    if task is not None and regions is not None and agents is not None:
        check_task(ctx, task, regions, agents)

    partition = None
    if (
        geometric
        and workspace is not None
        and regions is not None
        and all(r.polytope is not None for r in regions)
        and regions
    ):
        partition = Partition(workspace, tuple(r.polytope for r in regions))
        _check_partition(ctx, data, partition, regions)
    if ctx.errors or regions is None or agents is None or task is None or control is None:
        return None
    return Scenario(
        name=name,
        path=path,
        kind=kind,
        workspace=workspace,
        regions=regions,
        agents=agents,
        transitions=transitions or (),
        task=task,
        control=control,
        _partition=partition,
    )


def _named_entry(ctx, spec, fld: str, allowed, seen: set[str], what: str) -> str:
    """The checks every ``[[regions]]`` / ``[[agents]]`` table starts with: known keys, a
    string ``description``, a unique string ``name`` (returned, and added to ``seen``)."""
    _unknown(ctx, spec, fld, allowed)
    _text(ctx, spec, fld)
    name = _string(ctx, _get(ctx, spec, "name", f"{fld}.name"), f"{fld}.name")
    if name in seen:
        raise ctx.fail(f"{fld}.name", f"duplicate {what} name {name!r}")
    seen.add(name)
    return name


def _parse_regions(ctx, data, geometric, dim) -> tuple[Region, ...] | None:
    raw = data.get("regions")
    if not isinstance(raw, list) or not raw or not all(isinstance(r, dict) for r in raw):
        ctx.error("regions", "needs at least one [[regions]] table")
        return None
    out: list[Region | None] = []
    seen: set[str] = set()
    for i, spec in enumerate(raw):
        fld = f"regions[{i}]"
        try:
            name = _named_entry(ctx, spec, fld, _REGION, seen, "region")
            labels = _string_list(ctx, spec.get("labels", []), f"{fld}.labels")
            for lab in labels:
                if is_agent_suffixed(lab):
                    ctx.error(
                        f"{fld}.labels",
                        f"region {name!r}: label {lab!r} ends in "
                        "'_<digits>', which is reserved for agent propositions "
                        "(label_k = agent k is in a region labelled label)",
                    )
                elif not _valid_label(lab):
                    ctx.error(
                        f"{fld}.labels",
                        f"region {name!r}: label {lab!r} is not a valid "
                        "atomic proposition (letters, digits, '_'; not an LTL keyword; "
                        "not F, G or X followed by a non-digit)",
                    )
            obs = spec.get("observation", name)
            obs = _string(ctx, obs, f"{fld}.observation")
            secret = spec.get("secret", False)
            if not isinstance(secret, bool):
                raise ctx.fail(f"{fld}.secret", f"must be true or false, got {_show(secret)}")
            poly = None
            if geometric:
                try:
                    poly = _polytope(ctx, spec, fld, dim)
                except _Abort:
                    poly = None
                    out.append(None)
                    continue
            else:
                for key in ("vertices", "halfspaces", "bounds"):
                    if key in spec:
                        ctx.error(f"{fld}.{key}", "an abstract scenario's regions have no geometry")
            out.append(Region(name, frozenset(labels), obs, secret, poly))
        except _Abort:
            out.append(None)
    if any(r is None for r in out):
        return None
    return tuple(out)  # type: ignore[arg-type]


def _parse_task(ctx, data) -> Task | None:
    try:
        t = _table(
            ctx, data, "task", "task", {"ltl", "security", "beta", "allow_unknown", "description"}
        )
        if "task" not in data:
            raise ctx.fail("task", "a [task] table with 'ltl' is required")
        _text(ctx, t, "task")
        ltl = _string(ctx, _get(ctx, t, "ltl", "task.ltl"), "task.ltl")
        security = t.get("security", "none")
        if not isinstance(security, str) or security not in SECURITY_KINDS:
            ctx.error(
                "task.security",
                f"unknown security kind {_show(security)} (one of {', '.join(SECURITY_KINDS)})",
            )
            security = "none"
        beta = _number(ctx, t.get("beta", 0.5), "task.beta")
        if not 0.0 <= beta <= 1.0:
            raise ctx.fail("task.beta", f"must lie in [0, 1], got {beta}")
        allow = t.get("allow_unknown", False)
        if not isinstance(allow, bool):
            raise ctx.fail("task.allow_unknown", f"must be true or false, got {allow!r}")
        return Task(ltl, security, beta, allow)
    except _Abort:
        return None


def _parse_control(ctx, data) -> Control | None:
    try:
        c = _table(ctx, data, "control", "control", set(CONTROL_DEFAULTS))
        v = {**CONTROL_DEFAULTS, **c}
        horizon = _number(ctx, v["horizon"], "control.horizon")
        if not 0 < horizon <= MAX_HORIZON:
            raise ctx.fail(
                "control.horizon", f"must lie in (0, {MAX_HORIZON:g}] seconds, got {horizon!r}"
            )
        steps = v["steps"]
        if isinstance(steps, bool) or not isinstance(steps, int) or not 2 <= steps <= MAX_STEPS:
            raise ctx.fail(
                "control.steps", f"must be an integer in [2, {MAX_STEPS}], got {_show(steps)}"
            )
        crossing = _number(ctx, v["crossing"], "control.crossing")
        kc = round(crossing * steps)
        if not 0.0 < crossing < 1.0 or not 1 <= kc <= steps - 1:
            raise ctx.fail(
                "control.crossing",
                f"must lie in (0, 1) with 1 <= round(crossing * "
                f"steps) <= steps - 1, got {crossing}",
            )
        gamma = _number(ctx, v["gamma"], "control.gamma")
        if not 0 < gamma <= MAX_GAMMA:
            raise ctx.fail("control.gamma", f"must lie in (0, {_g(MAX_GAMMA)}], got {_g(gamma)}")
        if gamma * horizon / steps > 1.0:
            raise ctx.fail(
                "control.gamma",
                f"gamma * dt = {gamma * horizon / steps:.3g} must "
                "be <= 1 for the discrete-time CBF (raise steps or lower gamma)",
            )
        epsilon = _number(ctx, v["epsilon"], "control.epsilon")
        if not 0 <= epsilon <= MAX_GAMMA:
            raise ctx.fail(
                "control.epsilon", f"must lie in [0, {_g(MAX_GAMMA)}], got {_g(epsilon)}"
            )
        weight = v["weight"]
        if not isinstance(weight, str) or weight not in WEIGHT_KINDS:
            raise ctx.fail("control.weight", f"must be one of {WEIGHT_KINDS}, got {_show(weight)}")
        return Control(horizon, steps, crossing, gamma, epsilon, weight)
    except _Abort:
        return None


def _parse_transitions(ctx, raw, fld, names) -> tuple[TransitionSpec, ...] | None:
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        ctx.error(fld, "must be an array of tables [[...transitions]]")
        return None
    out: list[TransitionSpec] = []
    seen: set[tuple[str, str]] = set()
    for i, spec in enumerate(raw):
        f = f"{fld}[{i}]"
        try:
            _unknown(ctx, spec, f, {"from", "to", "weight"})
            src = _string(ctx, _get(ctx, spec, "from", f"{f}.from"), f"{f}.from")
            targets = _string_list(ctx, _get(ctx, spec, "to", f"{f}.to"), f"{f}.to", one=True)
            weight = None
            if "weight" in spec:
                weight = _number(ctx, spec["weight"], f"{f}.weight")
                if weight <= 0:
                    raise ctx.fail(
                        f"{f}.weight", f"must be > 0 (WTS weights are positive), got {weight}"
                    )
            if names is not None:
                if src not in names:
                    raise ctx.fail(f"{f}.from", f"unknown region name {src!r}")
                for t in targets:
                    if t not in names:
                        raise ctx.fail(f"{f}.to", f"unknown region name {t!r}")
            for t in targets:
                if (src, t) in seen:
                    raise ctx.fail(f"{f}.to", f"duplicate transition {src!r} -> {t!r}")
                seen.add((src, t))
            out.append(TransitionSpec(src, targets, weight))
        except _Abort:
            pass
    return tuple(out)


def _parse_agents(ctx, data, geometric, dim, regions, shared_transitions) -> tuple | None:
    raw = data.get("agents")
    if not isinstance(raw, list) or not raw or not all(isinstance(a, dict) for a in raw):
        ctx.error("agents", "needs at least one [[agents]] table")
        return None
    names = {r.name for r in regions} if regions is not None else None
    dyn: dict = {}
    if geometric:
        try:
            dyn = _table(ctx, data, "dynamics", "dynamics", _DYN)
        except _Abort:
            dyn = {}
    out: list[Agent] = []
    seen: set[str] = set()
    failed = False
    for i, spec in enumerate(raw):
        fld = f"agents[{i}]"
        try:
            name = _named_entry(ctx, spec, fld, _AGENT, seen, "agent")
            initial = _string_list(
                ctx, _get(ctx, spec, "initial", f"{fld}.initial"), f"{fld}.initial"
            )
            if not initial:
                raise ctx.fail(f"{fld}.initial", "needs at least one initial region")
            secret_list = None
            if "secret" in spec:
                secret_list = _string_list(ctx, spec["secret"], f"{fld}.secret")
            obs_over = spec.get("observation", {})
            if not isinstance(obs_over, dict) or not all(
                isinstance(v, str) and v for v in obs_over.values()
            ):
                raise ctx.fail(f"{fld}.observation", 'must be a table region = "symbol"')
            if names is not None:
                for q in initial:
                    if q not in names:
                        raise ctx.fail(f"{fld}.initial", f"unknown region name {q!r}")
                for q in secret_list or ():
                    if q not in names:
                        raise ctx.fail(f"{fld}.secret", f"unknown region name {q!r}")
                for q in obs_over:
                    if q not in names:
                        raise ctx.fail(f"{fld}.observation", f"unknown region name {q!r}")
            mats: dict[str, np.ndarray | None] = dict.fromkeys(_DYN)
            if geometric:
                mats = _parse_dynamics(ctx, spec, dyn, fld, dim)
            else:
                for key in _DYN:
                    if key in spec:
                        ctx.error(f"{fld}.{key}", "an abstract scenario has no dynamics")
            own = None
            if "transitions" in spec:
                if geometric:
                    raise ctx.fail(
                        f"{fld}.transitions", "per-agent transitions are for abstract scenarios"
                    )
                own = _parse_transitions(ctx, spec["transitions"], f"{fld}.transitions", names)
            if not geometric and not shared_transitions and not own:
                raise ctx.fail(
                    f"{fld}",
                    f"agent {name!r} has no transitions: give "
                    "[[transitions]] (shared) or [[agents.transitions]]",
                )
            if regions is None:
                failed = True
                continue
            secret = (
                frozenset(secret_list)
                if secret_list is not None
                else frozenset(r.name for r in regions if r.secret)
            )
            observation = {r.name: obs_over.get(r.name, r.observation) for r in regions}
            out.append(
                Agent(
                    name,
                    tuple(initial),
                    secret,
                    FrozenMap(observation),
                    transitions=own,
                    **mats,
                )
            )
        except _Abort:
            failed = True
    return None if failed else tuple(out)
