"""Geometry of the workspace (paper Sections 2.1 and 2.3): convex polytopes and partitions.

* :mod:`secmarl.geometry.polytope` -- :class:`Polytope` (H/V-representation, facets, centroid),
  :func:`chebyshev_ball`;
* :mod:`secmarl.geometry.partition` -- :class:`Partition` (adjacency, shared facets, point
  location with the facet rule), :func:`partition_of` a scenario.
"""

from typing import TYPE_CHECKING

from secmarl.util.lazy import exports

__all__ = [
    "Polytope",
    "chebyshev_ball",
    "Partition",
    "PartitionIssue",
    "partition_of",
    "FACET_TOL",
    "TOL",
]

__getattr__, __dir__ = exports(
    __name__,
    {
        "FACET_TOL": "secmarl.geometry.partition",
        "Partition": "secmarl.geometry.partition",
        "PartitionIssue": "secmarl.geometry.partition",
        "partition_of": "secmarl.geometry.partition",
        "TOL": "secmarl.geometry.polytope",
        "Polytope": "secmarl.geometry.polytope",
        "chebyshev_ball": "secmarl.geometry.polytope",
    },
)

if TYPE_CHECKING:  # the names as static tools see them; loaded on first use at run time
    from secmarl.geometry.partition import FACET_TOL, Partition, PartitionIssue, partition_of
    from secmarl.geometry.polytope import TOL, Polytope, chebyshev_ball
