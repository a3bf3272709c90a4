"""The collision hulls thinned for speed: inside the hull they replace and within its tolerance of it, by trimesh's own distances."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render.placement.physics import SIMPLIFY_M, hull_distance_m, shrunk, simplified

#: trimesh's signed distance is exact to rounding on these centimetre meshes
EPS_M = 1e-9
#: trimesh's own hull of thousands of near-duplicate points merges facets that qhull finds coplanar within ~0.1 um
MERGE_M = 1e-6


def fine_sphere() -> np.ndarray:
    """A 4 cm sphere's 2562 vertices, shrunk as a convex part is: clusters of near-duplicate vertices, as CoACD's parts get."""
    return shrunk(np.asarray(trimesh.creation.icosphere(subdivisions=4, radius=0.04).vertices, float))


# trimesh's hull of the 8868 clustered points has sliver triangles, whose barycentric solve divides by zero; the other
# triangles around each query point still give its distance
@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
def test_thinned_hull_inside_and_within_tolerance():
    points = fine_sphere()
    subset = simplified(points)
    full, thin = trimesh.convex.convex_hull(points), trimesh.convex.convex_hull(subset)
    # a subset of the points, so its hull lies inside theirs: no contact moves outwards
    assert {tuple(p) for p in subset.tolist()} <= {tuple(p) for p in points.tolist()}
    assert trimesh.proximity.signed_distance(full, subset).min() >= -MERGE_M
    # and every point within the tolerance of it (trimesh: negative outside), so no contact moves inwards by more
    outside_m = -trimesh.proximity.signed_distance(thin, points)
    assert outside_m.max() <= SIMPLIFY_M + EPS_M, outside_m.max()
    # thinned for real: the tolerance is used (the farthest point more than half of it outside) and the vertices few.
    # A sphere is the worst case: triangles inscribed within t of a radius R have circumradius <= sqrt(2 R t) (4 mm),
    # so at least about 490 vertices; the shrunk icosphere has 8868
    assert outside_m.max() > SIMPLIFY_M / 2
    assert len(subset) < len(full.vertices) / 5, (len(subset), len(full.vertices))


def test_a_hull_without_spare_vertices_kept_whole():
    """A box's 8 corners: any fewer would cut a corner off by far more than the tolerance."""
    box = np.asarray(trimesh.creation.box(extents=[0.06, 0.04, 0.03]).vertices, float)
    assert sorted(map(tuple, simplified(box).tolist())) == sorted(map(tuple, box.tolist()))


def test_hull_distance_is_trimesh_distance():
    """Points in and around a random polytope: the distance to it, 0 inside, as trimesh measures it to the hull's surface."""
    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(40, 3)) * 0.03
    hull = trimesh.convex.convex_hull(vertices)
    points = rng.normal(size=(300, 3)) * 0.04
    reference = np.maximum(-trimesh.proximity.signed_distance(hull, points), 0.0)
    assert (reference > 0).sum() > 50 and (reference == 0).sum() > 50  # both sides of the surface
    got = [hull_distance_m(p[None], vertices) for p in points]
    assert np.allclose(got, reference, rtol=0, atol=EPS_M)
    assert abs(hull_distance_m(points, vertices) - reference.max()) <= EPS_M  # all at once: the largest
