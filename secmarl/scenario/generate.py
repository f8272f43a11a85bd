"""Scenario generators for benchmarks and tests.

:func:`grid_scenario_text` writes a geometric scenario (TOML text, ``secmarl.scenario/1``) on a
``rows x cols`` grid of square cells: observations by horizontal row bands (the intruder sees
which band each agent is in), a few secret cells (never initial, never the last non-secret cell
of a band, so Type-A copies exist), ``goal`` cells and the task ``G F goal_1 & ... & G F goal_M``
(plus ``G !obs`` if obstacles are requested).  :func:`grid_scenario` loads it.

:func:`task_grid_text` is the general form the task levels of :mod:`secmarl.envs.tasks` draw
their layouts from: any task formula over named labels, one cell per label, per-agent secrets
(the cells of some labels), obstacle cells and a shared set of initial cells, all placed by one
seeded permutation of the cells.  :func:`layout_key` names a layout by its content (the text
without comments and name), so that two seeds giving the same placement are recognised.

Examples
--------
>>> sc = grid_scenario(3, 4, 2, seed=1)
>>> len(sc.regions), len(sc.agents), sc.task.ltl
(12, 2, 'G F goal_1 & G F goal_2')
"""

from __future__ import annotations

import numpy as np

from secmarl.scenario import Scenario, loads_scenario

__all__ = [
    "grid_scenario_text",
    "grid_scenario",
    "cell_name",
    "task_grid_text",
    "task_grid_scenario",
    "layout_key",
]

PAPER_A = [[0.1, -0.15], [-0.1, 0.2]]
PAPER_B = [[1.0, 0.0], [0.0, 1.0]]
PAPER_b = [0.2, 0.3]


def cell_name(row: int, col: int) -> str:
    """Name of the cell in ``row`` (0 = south) and ``col`` (0 = west): ``r{row}c{col}``."""
    return f"r{row}c{col}"


def _fmt(x) -> str:
    return repr(float(x))


_DYNAMICS = [
    "",
    "[dynamics]",
    f"A = {PAPER_A}",
    f"B = {PAPER_B}",
    f"b = {PAPER_b}",
    "u_min = [-3.0, -3.0]",
    "u_max = [3.0, 3.0]",
]
"""The ``[dynamics]`` table of every generated grid: the paper's double integrator."""


def _region_lines(r: int, c: int, cell: float, labels, band: int) -> list[str]:
    """The ``[[regions]]`` table of cell ``(r, c)`` (side ``cell``) in observation band ``band``."""
    x0, x1, y0, y1 = c * cell, (c + 1) * cell, r * cell, (r + 1) * cell
    return [
        "",
        "[[regions]]",
        f'name = "{cell_name(r, c)}"',
        f"bounds = [[{_fmt(x0)}, {_fmt(x1)}], [{_fmt(y0)}, {_fmt(y1)}]]",
        "labels = [" + ", ".join(f'"{lab}"' for lab in labels) + "]",
        f'observation = "y{band + 1}"',
    ]


def _task_and_control(ltl: str, security: str, horizon, steps, extra=()) -> list[str]:
    """The ``[task]`` (with the ``extra`` lines) and ``[control]`` tables of a generated grid."""
    return [
        "",
        "[task]",
        f'ltl = "{ltl}"',
        f'security = "{security}"',
        "beta = 0.5",
        *extra,
        "",
        "[control]",
        f"horizon = {_fmt(horizon)}",
        f"steps = {int(steps)}",
        "crossing = 0.5",
        "gamma = 1.0",
        "epsilon = 0.01",
        'weight = "energy"',
        "",
    ]


def grid_scenario_text(
    rows: int,
    cols: int,
    agents: int,
    *,
    cell: float = 2.0,
    bands: int | None = None,
    n_secret: int | None = None,
    n_obstacles: int = 0,
    seed: int = 0,
    security: str = "AB",
    horizon: float = 4.0,
    steps: int = 40,
    name: str | None = None,
) -> str:
    """TOML text of a ``rows x cols`` grid scenario with ``agents`` agents.

    Parameters
    ----------
    rows, cols, agents
        Grid size and number of agents (``agents <= cols``: agent ``k`` starts in cell
        ``(0, k)``).
    cell
        Side length of a cell; the workspace is ``[0, cols cell] x [0, rows cell]``.
    bands
        Number of observation bands (default ``min(rows, 3)``); band ``y1`` is the south.
    n_secret
        Number of secret cells (default: one per band); ``n_obstacles`` cells get ``obs``.
    seed
        Seed of the choice of secret, goal and obstacle cells.
    security, horizon, steps
        ``[task] security`` and ``[control]`` values.
    """
    if rows < 1 or cols < 2 or agents < 1 or agents > cols:
        raise ValueError("need rows >= 1, cols >= 2 and 1 <= agents <= cols")
    bands = min(rows, 3) if bands is None else bands
    if not 1 <= bands <= rows:
        raise ValueError("need 1 <= bands <= rows")
    rng = np.random.default_rng(seed)
    band_of = [r * bands // rows for r in range(rows)]
    initial = {(0, k) for k in range(agents)}
    free = [(r, c) for r in range(rows) for c in range(cols) if (r, c) not in initial]
    rng.shuffle(free)
    n_secret = bands if n_secret is None else n_secret
    secret: set[tuple[int, int]] = set()
    left = {b: sum(1 for r in range(rows) if band_of[r] == b) * cols for b in range(bands)}
    for rc in free:
        if len(secret) >= n_secret:
            break
        b = band_of[rc[0]]
        if left[b] > 1 and not any(band_of[s[0]] == b for s in secret if n_secret <= bands):
            secret.add(rc)
            left[b] -= 1
    rest = [rc for rc in free if rc not in secret]
    obstacles = set(rest[:n_obstacles])
    goals = rest[n_obstacles : n_obstacles + agents]
    lines = [
        "# generated by secmarl.scenario.generate.grid_scenario_text("
        f"{rows}, {cols}, {agents}, seed={seed})",
        'format = "secmarl.scenario/1"',
        f'name = "{name or f"grid_{rows}x{cols}_{agents}agents"}"',
        'kind = "geometric"',
        "",
        "[workspace]",
        f"bounds = [[0.0, {_fmt(cols * cell)}], [0.0, {_fmt(rows * cell)}]]",
    ]
    for r in range(rows):
        for c in range(cols):
            labels = []
            if (r, c) in goals:
                labels.append("goal")
            if (r, c) in obstacles:
                labels.append("obs")
            if (r, c) in initial:
                labels.append("home")
            lines += _region_lines(r, c, cell, labels, band_of[r])
            lines.append(f"secret = {'true' if (r, c) in secret else 'false'}")
    lines += _DYNAMICS
    for k in range(agents):
        lines += ["", "[[agents]]", f'name = "agent{k + 1}"', f'initial = ["{cell_name(0, k)}"]']
    ltl = " & ".join(f"G F goal_{k + 1}" for k in range(agents))
    if obstacles:
        ltl += " & G !obs"
    unknown = () if goals else ("allow_unknown = true  # the grid has no room for a goal cell",)
    lines += _task_and_control(ltl, security, horizon, steps, unknown)
    return "\n".join(lines)


def grid_scenario(rows: int, cols: int, agents: int, **kwargs) -> Scenario:
    """:func:`grid_scenario_text` loaded as a :class:`~secmarl.scenario.Scenario`."""
    text = grid_scenario_text(rows, cols, agents, **kwargs)
    return loads_scenario(text, source=f"<grid {rows}x{cols}, {agents} agents>")


def task_grid_text(
    rows: int,
    cols: int,
    agents: int,
    *,
    ltl: str,
    labels: tuple[str, ...],
    secrets: tuple[tuple[str, ...], ...] = (),
    n_obstacles: int = 0,
    n_initial: int = 1,
    bands: int | None = None,
    seed: int = 0,
    security: str = "AB",
    cell: float = 2.0,
    horizon: float = 4.0,
    steps: int = 40,
    name: str | None = None,
) -> str:
    """TOML text of a ``rows x cols`` grid layout for the task ``ltl``.

    One seeded permutation of the cells places, in this order: ``n_initial`` initial cells
    (the initial set ``Q_0`` of every agent), one cell per entry of ``labels`` (its only
    label), then ``n_obstacles`` cells labelled ``obs``.  Observations are horizontal row bands
    as in :func:`grid_scenario_text`; no region is secret for every agent: agent ``k``'s secret
    regions are the cells of the labels ``secrets[k - 1]`` (``[[agents]] secret``).

    Parameters
    ----------
    rows, cols, agents
        Grid size and number of agents.
    ltl
        The task formula (propositions ``label_k``).
    labels
        Distinct label names, one cell each.
    secrets
        Per agent, the labels whose cells are its secret regions (empty: no secrets).
    n_obstacles, n_initial
        Numbers of obstacle and initial cells.
    bands
        Number of observation bands (default ``min(rows, 3)``).
    seed
        Seed of the placement.
    security, cell, horizon, steps, name
        ``[task] security``, the cell side, ``[control]`` values and the scenario's name.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If the cells do not suffice, a label repeats, ``secrets`` has the wrong length or names
        an unknown label.

    Examples
    --------
    >>> text = task_grid_text(2, 3, 1, ltl="F goal_1 & G !obs", labels=("goal",),
    ...                       n_obstacles=1, seed=3)
    >>> sc = loads_scenario(text)
    >>> sorted(lab for r in sc.regions for lab in r.labels)
    ['goal', 'obs']
    """
    labels = tuple(labels)
    if len(set(labels)) != len(labels):
        raise ValueError(f"labels must be distinct, got {labels}")
    if secrets and len(secrets) != agents:
        raise ValueError(f"secrets needs one entry per agent ({agents}), got {len(secrets)}")
    for own in secrets:
        unknown = sorted(set(own) - set(labels))
        if unknown:
            raise ValueError(f"secret labels {unknown} are not in labels {labels}")
    if rows < 1 or cols < 1 or agents < 1 or n_initial < 1:
        raise ValueError("need rows, cols, agents, n_initial >= 1")
    if n_initial + len(labels) + n_obstacles > rows * cols:
        raise ValueError(f"{rows} x {cols} cells cannot hold the initial, label and obstacle cells")
    bands = min(rows, 3) if bands is None else bands
    if not 1 <= bands <= rows:
        raise ValueError("need 1 <= bands <= rows")
    band_of = [r * bands // rows for r in range(rows)]
    rng = np.random.default_rng(seed)
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    order = [cells[i] for i in rng.permutation(len(cells))]
    initial = order[:n_initial]
    label_cell = dict(zip(labels, order[n_initial : n_initial + len(labels)], strict=True))
    start = n_initial + len(labels)
    obstacles = set(order[start : start + n_obstacles])
    cell_labels = {rc: [lab] for lab, rc in label_cell.items()}
    for rc in obstacles:
        cell_labels[rc] = ["obs"]
    lines = [
        f"# generated by secmarl.scenario.generate.task_grid_text({rows}, {cols}, {agents}, "
        f"seed={seed})",
        'format = "secmarl.scenario/1"',
        f'name = "{name or f"task_grid_{rows}x{cols}_{agents}agents"}"',
        'kind = "geometric"',
        "",
        "[workspace]",
        f"bounds = [[0.0, {_fmt(cols * cell)}], [0.0, {_fmt(rows * cell)}]]",
    ]
    for r, c in cells:
        lines += _region_lines(r, c, cell, cell_labels.get((r, c), []), band_of[r])
    lines += _DYNAMICS
    q0 = ", ".join(f'"{cell_name(*rc)}"' for rc in sorted(initial))
    for k in range(agents):
        own = sorted(cell_name(*label_cell[lab]) for lab in (secrets[k] if secrets else ()))
        lines += [
            "",
            "[[agents]]",
            f'name = "drone_{k + 1}"',
            f"initial = [{q0}]",
            "secret = [" + ", ".join(f'"{q}"' for q in own) + "]",
        ]
    lines += _task_and_control(ltl, security, horizon, steps)
    return "\n".join(lines)


def task_grid_scenario(rows: int, cols: int, agents: int, **kwargs) -> Scenario:
    """:func:`task_grid_text` loaded as a :class:`~secmarl.scenario.Scenario`."""
    text = task_grid_text(rows, cols, agents, **kwargs)
    return loads_scenario(text, source=f"<task grid {rows}x{cols}, {agents} agents>")


def layout_key(text: str) -> str:
    """SHA-256 (hex) of a scenario text without its comment lines and its ``name`` line.

    Two texts that differ only in how they were named or generated (the seed in the header
    comment) have the same key: the key identifies the layout itself.

    Examples
    --------
    >>> a = task_grid_text(2, 2, 1, ltl="F goal_1", labels=("goal",), seed=0, name="a")
    >>> b = task_grid_text(2, 2, 1, ltl="F goal_1", labels=("goal",), seed=0, name="b")
    >>> layout_key(a) == layout_key(b)
    True
    """
    import hashlib

    kept = [
        line
        for line in text.splitlines()
        if not line.lstrip().startswith("#") and not line.startswith("name =")
    ]
    return hashlib.sha256("\n".join(kept).encode()).hexdigest()
