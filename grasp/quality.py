"""Grasp quality: the Ferrari–Canny epsilon (L1) of point contacts and contact patches.

Each contact's Coulomb cone is approximated by a pyramid of `edges` forces
f = n + μ (cos θ t1 + sin θ t2) (unit normal component); each edge gives the primitive wrench
w = [f; (p − c) × f / L]. A contact patch (a hydroelastic contact) of radius a also resists a
twist about its normal, up to (2/3) μ a f_n for a disc pressed evenly (the soft-finger model):
it adds the two wrenches [n; ((p − c) × n ± (2/3) μ a n) / L]. Epsilon is the radius of the
largest ball about the origin inside the convex hull of all primitive wrenches, and 0 when the
origin is not strictly inside it.

How it is fast and still exact. The full hull of 80–160 points in 6-D has thousands of facets
(about 26 ms and 114 ms with scipy's Qhull), yet only the facet nearest the origin matters.
`support_epsilon` grows an inner hull Q from a few support points, the way EPA does: Q's facet
nearest the origin has normal u and offset b; if no wrench reaches beyond b along u (the
support function h(u) = max_i w_i·u equals b), that plane also supports the whole hull P, and
since the ball of radius b fits in Q ⊂ P, epsilon is exactly b. Otherwise the support points of
the nearest facets are added to Q and the step repeats. Q ends up with a small fraction of P's
vertices and facets. Q is built with Qhull's pre-merging off ("Q0"), about twice as fast on
these hulls as its default exact pre-merges; a round Qhull refuses that way (coplanar wrenches
it cannot triangulate unmerged) is built again with the default merging. `hull_epsilon` is
the plain full-hull evaluation it is tested against.
"""

import numpy as np
from scipy.spatial import ConvexHull, QhullError

MIN_WRENCHES = 7  # a full-dimensional hull in 6-D needs at least 7 points


def _points_array(name, value):
    array = np.asarray(value, dtype=float)
    if array.size == 0:
        return array.reshape(0, 3)
    if array.ndim == 1 and array.size == 3:
        array = array.reshape(1, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"ferrari_canny: {name} must have shape (n, 3), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"ferrari_canny: {name} contains NaN or infinite values")
    return array


def _tangents(normals):
    """Two unit tangents per unit normal, orthogonal to it and to each other."""
    # Cross with the coordinate axis least aligned with each normal: never near-parallel.
    axes = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    t1 = np.cross(normals, axes)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def primitive_wrenches(points, normals, center, mu, *, edges=8, length=None,
                       patch_radii=None):
    """The primitive wrenches (n·edges, plus two per patch), and the torque scale L used.

    Contacts whose normal has zero length are dropped (no cone can be built there). L is
    `length` if given, else the largest distance of the points from `center`. `patch_radii`
    (one per contact, m; 0 for a point) adds each patch's torsional wrenches.
    """
    points = _points_array("points", points)
    normals = _points_array("normals", normals)
    center = np.asarray(center, dtype=float).reshape(-1)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise ValueError(f"ferrari_canny: center must be 3 finite numbers, got {center}")
    if points.shape != normals.shape:
        raise ValueError(f"ferrari_canny: points {points.shape} and normals {normals.shape} "
                         "differ in shape")
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (len(points),)).copy()
    if not np.all(np.isfinite(mu)):
        raise ValueError("ferrari_canny: mu contains NaN or infinite values")
    if np.any(mu < 0):
        raise ValueError(f"ferrari_canny: mu must be >= 0, got {mu.min()}")
    if int(edges) != edges or edges < 1:
        raise ValueError(f"ferrari_canny: edges must be a positive integer, got {edges}")
    if length is not None and not (np.isfinite(length) and length > 0):
        raise ValueError(f"ferrari_canny: length must be a positive number, got {length}")
    radii = np.zeros(len(points)) if patch_radii is None else \
        np.broadcast_to(np.asarray(patch_radii, dtype=float), (len(points),)).copy()
    if not np.all(np.isfinite(radii)) or np.any(radii < 0):
        raise ValueError("ferrari_canny: patch_radii must be finite and >= 0")
    norms = np.linalg.norm(normals, axis=1)
    keep = norms > 1e-12
    points, normals, mu = points[keep], normals[keep] / norms[keep, None], mu[keep]
    radii = radii[keep]
    r = points - center
    if length is None:
        length = float(np.max(np.linalg.norm(r, axis=1))) if len(r) else 0.0
    if len(points) == 0 or length <= 0:
        return np.zeros((0, 6)), length
    t1, t2 = _tangents(normals)
    theta = 2 * np.pi * np.arange(int(edges)) / int(edges)
    # forces[i, k] = n_i + mu_i (cos θ_k t1_i + sin θ_k t2_i)
    forces = (normals[:, None, :] + mu[:, None, None]
              * (np.cos(theta)[None, :, None] * t1[:, None, :]
                 + np.sin(theta)[None, :, None] * t2[:, None, :]))
    torques = np.cross(r[:, None, :], forces) / length
    wrenches = np.concatenate([forces, torques], axis=2).reshape(-1, 6)
    patches = radii > 0
    if not patches.any():
        return wrenches, length
    n, twist = normals[patches], (2.0 / 3.0) * (mu * radii)[patches, None] * normals[patches]
    about = np.cross(r[patches], n)
    torsion = np.concatenate([np.hstack([n, (about + twist) / length]),
                              np.hstack([n, (about - twist) / length])])
    return np.vstack([wrenches, torsion]), length


def _usable(wrenches):
    """Unique wrenches, or None when they cannot enclose the origin in 6-D."""
    if len(wrenches) < MIN_WRENCHES:
        return None
    unique = np.unique(np.round(wrenches, 12), axis=0)
    if len(unique) < MIN_WRENCHES:
        return None
    scale = max(1.0, float(np.abs(unique).max()))
    if np.linalg.matrix_rank(unique - unique.mean(axis=0), tol=1e-9 * scale) < 6:
        return None  # flat: the hull has no interior
    return unique


def hull_epsilon(wrenches) -> float:
    """Epsilon from the full convex hull (the plain reference evaluation)."""
    points = _usable(np.asarray(wrenches, dtype=float))
    if points is None:
        return 0.0
    return _full_hull_epsilon(points)


def _full_hull_epsilon(points) -> float:
    try:
        hull = ConvexHull(points)
    except QhullError:
        # Nearly degenerate input can defeat Qhull's exact merging; joggling the input by
        # about 1e-11 of its size gives a hull, with epsilon within that of exact.
        try:
            hull = ConvexHull(points, qhull_options="QJ")
        except QhullError:
            return 0.0  # degenerate beyond repair: no interior to measure
    return float(max((-hull.equations[:, -1]).min(), 0.0))


# Start directions: the 6 axes and the negative diagonal, a simplex about the origin.
_START_DIRECTIONS = np.vstack([np.eye(6), -np.ones((1, 6)) / np.sqrt(6)])
_UNMERGED = "Qt Q0"  # triangulated output, no pre-merging


def _inner_hull(points) -> ConvexHull:
    try:
        return ConvexHull(points, qhull_options=_UNMERGED)
    except QhullError:
        return ConvexHull(points)  # the default options merge what Q0 could not triangulate


def support_epsilon(wrenches, *, batch=8, tol=1e-12) -> float:
    """Epsilon by growing an inner hull until its nearest facet supports the whole hull.

    Each round adds the support points of its `batch` nearest facets (8: fewer points join Q
    than with 16 and real grasps' rounds ran faster; README, "Speed")."""
    points = _usable(np.asarray(wrenches, dtype=float))
    if points is None:
        return 0.0
    scale = float(np.abs(points).max())
    in_hull = np.zeros(len(points), dtype=bool)
    in_hull[np.argmax(points @ _START_DIRECTIONS.T, axis=0)] = True
    if in_hull.sum() < MIN_WRENCHES:
        in_hull[np.argmax(points @ -_START_DIRECTIONS.T, axis=0)] = True
    # Each round builds Q afresh. Qhull's incremental mode (ConvexHull(incremental=True) with
    # add_points) can meet an internal error (qh_matchdupridge) outside scipy's error guard,
    # and Qhull then exits the whole process (status 7; a test holds such a wrench set).
    try:
        hull = _inner_hull(points[in_hull])
        while True:
            equations = hull.equations
            offsets = -equations[:, 6]
            k = min(batch, len(offsets))
            nearest = np.argpartition(offsets, k - 1)[:k]
            nearest = nearest[np.argsort(offsets[nearest])]
            # Support values along the nearest facets' normals, over all wrenches.
            reach = points @ equations[nearest, :6].T
            best = np.argmax(reach, axis=0)
            beyond = reach[best, np.arange(k)] > offsets[nearest] + tol * scale
            new = np.unique(best[beyond])
            new = new[~in_hull[new]]
            if not beyond[0] or len(new) == 0:
                # The nearest facet's plane supports the whole hull: epsilon is its offset.
                return float(max(offsets[nearest[0]], 0.0))
            in_hull[new] = True
            hull = _inner_hull(points[in_hull])
    except QhullError:
        return _full_hull_epsilon(points)


def ferrari_canny(points, normals, center, mu, *, edges=8, length=None,
                  patch_radii=None) -> float:
    """The L1 Ferrari–Canny epsilon of point contacts given in one frame.

    points, normals: (n, 3) contact points and normals pointing into the object; center: the
    object's centre of mass; mu: the friction coefficient (one, or one per contact); edges: the
    friction pyramid's edge count; length: the torque scale L (the object's largest distance
    from its centre of mass to its surface), by default the largest distance of the points from
    the centre; patch_radii: each contact patch's radius (m), 0 for a point contact. Degenerate
    finite input gives 0; NaN or infinite input raises ValueError.
    """
    wrenches, _ = primitive_wrenches(points, normals, center, mu, edges=edges, length=length,
                                     patch_radii=patch_radii)
    return support_epsilon(wrenches)


def random_contacts(rng, n, mu=0.5, radius_m=0.05):
    """n contacts on an ellipsoid with normals roughly inward, for tests and benchmarks.

    Returns (points, normals, center, mu); with friction it is almost always force closure.
    """
    points = rng.normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    points *= radius_m * np.array([1.0, 1.0, 1.5])
    normals = (-points / np.linalg.norm(points, axis=1, keepdims=True)
               + 0.2 * rng.normal(size=(n, 3)))
    return points, normals, np.array([0.0, 0.0, 0.002]), mu


def spread_contacts(rng, n, mu=0.5, radius_m=0.04):
    """n contacts uniform on a sphere, normals at its centre: a nearly round wrench hull,
    whose nearest facet is the hardest to find (the inner hull grows large)."""
    points = rng.normal(size=(n, 3))
    points *= radius_m / np.linalg.norm(points, axis=1, keepdims=True)
    return points, -points / radius_m, np.zeros(3), mu
