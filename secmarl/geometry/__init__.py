"""Geometry of the workspace (paper Sections 2.1 and 2.3): convex polytopes and partitions.

* :mod:`secmarl.geometry.polytope` -- :class:`Polytope` (H/V-representation, facets, centroid),
  :func:`chebyshev_ball`;
* :mod:`secmarl.geometry.partition` -- :class:`Partition` (adjacency, shared facets, point
  location with the facet rule), :func:`partition_of` a scenario.
"""

from secmarl.geometry.partition import FACET_TOL, Partition, PartitionIssue, partition_of
from secmarl.geometry.polytope import TOL, Polytope, chebyshev_ball

__all__ = [
    "Polytope",
    "chebyshev_ball",
    "Partition",
    "PartitionIssue",
    "partition_of",
    "FACET_TOL",
    "TOL",
]
