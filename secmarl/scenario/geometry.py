"""Private helpers of :mod:`secmarl.scenario` for geometric scenarios.

Reading an agent's affine dynamics ``x' = A x + B u + b`` and input box (per agent or from the
shared ``[dynamics]`` table), and checking that the regions partition the workspace (no gap, no
overlap, nothing outside), with each problem reported on the region's geometry field.

Not part of the public API: import from :mod:`secmarl.scenario`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from secmarl.geometry import Partition
from secmarl.scenario.fields import _matrix

__all__: list[str] = []  # private module; the names are used by secmarl.scenario


def _parse_dynamics(ctx, spec, dyn, fld, dim) -> dict[str, np.ndarray]:
    def pick(key: str):
        if key in spec:
            return spec[key], f"{fld}.{key}"
        if key in dyn:
            return dyn[key], f"dynamics.{key}"
        raise ctx.fail(f"{fld}.{key}", "is required (in [[agents]] or a shared [dynamics])")

    n = dim
    v, f = pick("A")
    A = _matrix(ctx, v, f, (n, n))
    v, f = pick("B")
    B = _matrix(ctx, v, f, (n, None))
    m = B.shape[1]
    v, f = pick("b")
    b = _matrix(ctx, v, f, (n,))
    v, f = pick("u_min")
    u_min = _matrix(ctx, v, f, (m,))
    v, f2 = pick("u_max")
    u_max = _matrix(ctx, v, f2, (m,))
    if np.any(u_min > u_max):
        k = int(np.argmax(u_min > u_max))
        # report the per-agent value (it overrides the shared table); both alike: u_min
        where = f2 if f2.startswith("agents") and not f.startswith("agents") else f
        raise ctx.fail(
            where, f"u_min > u_max in component {k} ({float(u_min[k])!r} > {float(u_max[k])!r})"
        )
    return {"A": A, "B": B, "b": b, "u_min": u_min, "u_max": u_max}


def _geometry_key(spec: Mapping) -> str:
    for key in ("vertices", "halfspaces", "bounds"):
        if key in spec:
            return key
    return "name"


def _check_partition(ctx, data, partition: Partition, regions) -> None:
    raw = data["regions"]
    try:
        issues = partition.issues()
    except (ValueError, RuntimeError) as err:  # RuntimeError: scipy's QhullError
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        ctx.error("regions", f"the partition cannot be checked (degenerate geometry): {first}")
        return
    for issue in issues:
        if issue.kind == "gap":
            hole = _find_gap_point(partition)
            where = (
                ""
                if hole is None
                else " e.g. at " + "(" + ", ".join(f"{c:.3g}" for c in hole) + ")"
            )
            ctx.error("regions", f"the regions leave gaps in the workspace: {issue.message}{where}")
            continue
        i = issue.regions[0]
        fld = f"regions[{i}].{_geometry_key(raw[i])}"
        if issue.kind == "outside":
            ctx.error(
                fld, f"region {regions[i].name!r} lies outside the workspace ({issue.message})"
            )
        else:
            j = issue.regions[1]
            ctx.error(
                f"regions[{j}].{_geometry_key(raw[j])}",
                f"region {regions[j].name!r} overlaps region {regions[i].name!r} ({issue.message})",
            )


def _find_gap_point(partition: Partition) -> np.ndarray | None:
    ws = partition.workspace
    if ws.dim > 3:
        return None
    box = ws.bbox
    grids = np.meshgrid(*[np.linspace(lo, hi, 81)[1:-1] for lo, hi in box], indexing="ij")
    pts = np.stack([g.ravel() for g in grids], axis=1)
    pts = pts[ws.contains(pts, -1e-9)]
    loc = partition.locate(pts)
    miss = pts[loc < 0]
    return miss[0] if len(miss) else None
