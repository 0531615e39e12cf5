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
since the ball of radius b fits in Q ⊂ P, epsilon is exactly b. Otherwise the support point
along u joins Q and the step repeats. Q ends up with a small fraction of P's vertices.

Q is grown in place (`_ExpandingHull`, beneath-beyond: the facets the new point sees go, and
each ridge on the horizon is joined to it, its plane a combination of the two planes that met
there), in numpy, not rebuilt by Qhull each round: Qhull's own incremental mode can exit the
whole process (below). Before its value is used the grown Q is checked: every corner beneath
every facet. Where rounding broke it (nearly coplanar wrenches, as on a box's flat faces in a
few percent of grasps), the rounds are run again the old way, Qhull building each Q afresh
with pre-merging off ("Q0"; a round Qhull refuses that way is built again with the default
merging). `hull_epsilon` is the plain full-hull evaluation both are tested against.
"""

import functools

import numpy as np
from scipy.spatial import ConvexHull, QhullError

MIN_WRENCHES = 7  # a full-dimensional hull in 6-D needs at least 7 points


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])  # column orders for `_cross`
_AXES = np.eye(3)


def _points_array(name, value):
    array = np.asarray(value, dtype=float)
    if array.size == 0:
        return array.reshape(0, 3)
    if array.ndim == 1 and array.size == 3:
        array = array.reshape(1, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"ferrari_canny: {name} must have shape (n, 3), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"ferrari_canny: {name} contains NaN or infinite values")
    return array


def _cross(a, b):
    """Row-wise cross products of (n, 3) arrays, a × b = a[:, (1, 2, 0)] b[:, (2, 0, 1)] −
    a[:, (2, 0, 1)] b[:, (1, 2, 0)] with whole columns taken at once (np.cross costs about
    20 times as much on these small arrays, and column by column twice as much)."""
    return a.take(_NEXT, axis=1) * b.take(_AFTER, axis=1) - \
        a.take(_AFTER, axis=1) * b.take(_NEXT, axis=1)


def _tangents(normals):
    """Two unit tangents per unit normal, orthogonal to it and to each other."""
    # Cross with the coordinate axis least aligned with each normal: never near-parallel.
    axes = _AXES.take(np.argmin(np.abs(normals), axis=1), axis=0)
    t1 = _cross(normals, axes)
    t1 /= np.sqrt((t1 * t1).sum(axis=1, keepdims=True))
    t2 = _cross(normals, t1)
    return t1, t2


@functools.lru_cache(maxsize=None)
def _pyramid(edges):
    """cos θ and sin θ of a pyramid's edges, θ = 2π k / edges (shared: read-only)."""
    theta = 2 * np.pi * np.arange(edges) / edges
    cos, sin = np.cos(theta), np.sin(theta)
    cos.flags.writeable = sin.flags.writeable = False
    return cos, sin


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
    if center.shape != (3,) or not np.isfinite(center).all():
        raise ValueError(f"ferrari_canny: center must be 3 finite numbers, got {center}")
    if points.shape != normals.shape:
        raise ValueError(f"ferrari_canny: points {points.shape} and normals {normals.shape} "
                         "differ in shape")
    mu = np.asarray(mu, dtype=float)
    mu = np.full(len(points), mu) if mu.ndim == 0 else \
        np.broadcast_to(mu, (len(points),)).copy()
    if not np.isfinite(mu).all():
        raise ValueError("ferrari_canny: mu contains NaN or infinite values")
    if (mu < 0).any():
        raise ValueError(f"ferrari_canny: mu must be >= 0, got {mu.min()}")
    if int(edges) != edges or edges < 1:
        raise ValueError(f"ferrari_canny: edges must be a positive integer, got {edges}")
    if length is not None and not (np.isfinite(length) and length > 0):
        raise ValueError(f"ferrari_canny: length must be a positive number, got {length}")
    radii = None
    if patch_radii is not None:
        radii = np.broadcast_to(np.asarray(patch_radii, dtype=float), (len(points),)).copy()
        if not np.isfinite(radii).all() or (radii < 0).any():
            raise ValueError("ferrari_canny: patch_radii must be finite and >= 0")
    # (Norms as np.linalg.norm takes them, without its call's cost.)
    norms = np.sqrt((normals * normals).sum(axis=1))
    keep = norms > 1e-12
    if not keep.all():
        points, normals, norms, mu = points[keep], normals[keep], norms[keep], mu[keep]
        radii = None if radii is None else radii[keep]
    normals = normals / norms[:, None]
    r = points - center
    if length is None:
        length = float(np.sqrt((r * r).sum(axis=1).max())) if len(r) else 0.0
    if len(points) == 0 or length <= 0:
        return np.zeros((0, 6)), length
    t1, t2 = _tangents(normals)
    cos, sin = _pyramid(int(edges))
    # forces[i, k] = n_i + mu_i (cos θ_k t1_i + sin θ_k t2_i), and the torque is linear in the
    # force: each edge's wrench is [1, mu cos θ, mu sin θ] times the contact's basis wrenches
    # [n; r × n / L], [t1; r × t1 / L], [t2; r × t2 / L], all three from one cross product.
    count = len(normals)
    forces = np.concatenate([normals, t1, t2])                          # (3n, 3)
    torques = _cross(np.concatenate([r, r, r]), forces)
    torques /= length
    basis = np.hstack([forces, torques]).reshape(3, count, 6).transpose(1, 0, 2)  # (n, 3, 6)
    coefficients = np.empty((count, int(edges), 3))
    coefficients[:, :, 0] = 1.0
    coefficients[:, :, 1] = mu[:, None] * cos
    coefficients[:, :, 2] = mu[:, None] * sin
    wrenches = (coefficients @ basis).reshape(-1, 6)
    patches = None if radii is None else radii > 0
    if patches is None or not patches.any():
        return wrenches, length
    n, twist = normals[patches], (2.0 / 3.0) * (mu * radii)[patches, None] * normals[patches]
    about = _cross(r[patches], n)
    torsion = np.concatenate([np.hstack([n, (about + twist) / length]),
                              np.hstack([n, (about - twist) / length])])
    return np.vstack([wrenches, torsion]), length


# A fixed direction to sort wrenches along: equal rows sort next to each other.
_PROJECTION = np.random.default_rng(6).normal(size=6)


def _distinct(wrenches):
    """Unique wrenches (equal to 12 decimals: one), or None when too few are left to enclose
    the origin in 6-D."""
    if len(wrenches) < MIN_WRENCHES:
        return None
    rounded = np.round(wrenches, 12)
    rounded = rounded.take(np.argsort(rounded @ _PROJECTION, kind="stable"), axis=0)
    repeated = np.zeros(len(rounded), dtype=bool)
    repeated[1:] = (rounded[1:] == rounded[:-1]).all(axis=1)
    unique = rounded[~repeated]
    return None if len(unique) < MIN_WRENCHES else unique


# A flat set's hull lies in a slab as thin as its least singular value, and so does any ball
# in it: an epsilon above this (times max(1, scale)) is never a flat set's.
_NOT_FLAT_ABOVE = 1e-6


def _flat(unique) -> bool:
    """Whether the wrenches' hull has no interior (their least singular value about their
    mean is within 1e-9 of max(1, their scale))."""
    scale = max(1.0, float(np.abs(unique).max()))
    centred = unique - unique.sum(axis=0) / len(unique)  # (the mean, without np.mean's cost)
    return bool(np.linalg.svd(centred, compute_uv=False)[-1] <= 1e-9 * scale)


def _usable(wrenches):
    """Unique wrenches (equal to 12 decimals: one), or None when they cannot enclose the
    origin in 6-D."""
    unique = _distinct(wrenches)
    return None if unique is None or _flat(unique) else unique


class _Flat(Exception):
    """The wrenches' hull has no interior: epsilon is 0."""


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
# Tolerances relative to the largest wrench component: a new point less than _SEEN beneath a
# facet's plane (beyond it, or on it) replaces the facet; the hull is done, and checked, within
# _SUPPORTED (rounding over many facets built on one another stays within it).
_SEEN, _SUPPORTED = 1e-11, 1e-10
_LABEL_SEED = 20261223


def _labels(count):
    """A fixed random label per wrench: a ridge's key is the sum of its five corners' labels
    (wrapping in int64), whatever order they come in."""
    return np.random.default_rng(_LABEL_SEED).integers(-2**62, 2**62, size=count,
                                                       dtype=np.int64)


_LABELS = _labels(4096)
# The simplex on 7 points: facet i leaves out point i (its corners, the other six).
_OTHERS = np.array([[j for j in range(7) if j != i] for i in range(7)])
# Its slot partners: facet i's slot s names facet g = _OTHERS[i, s], whose slot naming i
# is i, or i − 1 where i > g.
_SIMPLEX_PARTNERS = 6 * _OTHERS + np.arange(7)[:, None] - (np.arange(7)[:, None] > _OTHERS)
_PLACES = np.arange(6 * 8192)  # slot places, kept: slices of it cost less than aranges
_SWAPPED = _PLACES ^ 1  # 1, 0, 3, 2, ...: each pair's other member
_NOT_A_KEY = np.iinfo(np.int64).max
_CHUNK = 2048  # facets checked at a time (mostly all): the check's arrays stay small


def _places(count):
    """0, 1, ..., count − 1 (a slice of the kept range where it reaches)."""
    return _PLACES[:count] if count <= len(_PLACES) else np.arange(count)


def _swapped(count):
    """1, 0, 3, 2, ... to count (a slice of the kept one where it reaches)."""
    return _SWAPPED[:count] if count <= len(_SWAPPED) else np.arange(count) ^ 1


class _Inconsistent(Exception):
    """Rounding broke the expanding hull: the evaluation falls back to Qhull's rounds."""


def _start(points):
    """Indices of the support points along the start directions (7 or more)."""
    picked = np.zeros(len(points), dtype=bool)
    picked[np.argmax(points @ _START_DIRECTIONS.T, axis=0)] = True
    if picked.sum() < MIN_WRENCHES:
        picked[np.argmax(points @ -_START_DIRECTIONS.T, axis=0)] = True
    return np.flatnonzero(picked)


def _partners(neighbours):
    """The slot partners (`_ExpandingHull.partners`) of a hull given by its facets'
    neighbours, as Qhull gives them."""
    facing = neighbours[neighbours] == np.arange(len(neighbours))[:, None, None]
    if not np.all(facing.sum(axis=2) == 1):
        raise _Inconsistent("a facet does not face back")
    return 6 * neighbours + facing.argmax(axis=2)


class _ExpandingHull:
    """The triangulated hull of some of the wrenches, grown one wrench at a time
    (beneath-beyond): the facets a new point sees go, and each ridge between a facet it sees
    and one it does not (the horizon) is joined to it.

    Facet i has corners `vertices[i]`, plane `planes[i]` = [n, b] (n·w = b, n the outward unit
    normal; b = inf once the facet is gone) and `partners[i, s]` = 6 g + t: across the ridge
    that leaves out corner s lies facet g, whose slot t is that ridge. The partners pair the
    slots (read flat, partners[partners[x]] = x), so the slot facing back across the horizon
    is one lookup. A new facet's plane is found from its two parents' planes, which
    share its ridge: their combination d_f [n_g, b_g] − d_g [n_f, b_f], with d the new point's
    distances beyond f (seen) and g (not), passes through the ridge and the new point, and
    has beneath it whatever lay beneath both: no hull rebuilt, and a linear solve only where
    rounding loses that combination."""

    def __init__(self, points, start, tol, flat=lambda: False):
        """`flat`: whether the points' hull has no interior (asked, and _Flat raised if so,
        only before Qhull builds the start hull: a standing simplex shows an interior)."""
        self.tol = tol
        self.inside = points[start].mean(axis=0)
        self.lifted = np.hstack([points, -np.ones((len(points), 1))])  # [w, −1]: plane · it
        self.labels = _LABELS[:len(points)] if len(points) <= len(_LABELS) else \
            _labels(len(points))
        simplex = self._simplex(points, start) if len(start) == MIN_WRENCHES else None
        if simplex is None:
            if flat():
                raise _Flat
            hull = _inner_hull(points[start])
            simplex = (start[hull.simplices], _partners(hull.neighbors),
                       np.hstack([hull.equations[:, :6], -hull.equations[:, 6:]]))
        vertices, partners, planes = simplex
        self.count = len(vertices)
        capacity = max(8192, 2 * self.count)
        # Rows from `count` on are unused (never read): left unwritten, their pages untouched.
        self.vertices = np.empty((capacity, 6), dtype=np.intp)
        self.partners = np.empty((capacity, 6), dtype=np.intp)
        self.planes = np.empty((capacity, 7))
        self.vertices[:self.count], self.partners[:self.count] = vertices, partners
        self.planes[:self.count] = planes

    @property
    def neighbours(self):
        """neighbours[i, s]: the facet across facet i's ridge that leaves out corner s."""
        return self.partners[:self.count] // 6

    def _simplex(self, points, start):
        """The 7 facets of the simplex on 7 start points (facet i leaves out point i, and its
        neighbour across the ridge leaving out its corner j is facet j), or None if the
        simplex is too flat to stand on."""
        corners = self.lifted[start[_OTHERS]]                       # (7, 6, 7)
        opposite = points[start]
        try:
            planes = self._plane_through(corners, np.zeros(7, dtype=np.intp),
                                         inside=opposite)
        except _Inconsistent:
            return None
        # Each facet must leave its opposite point clearly beneath it.
        if not np.all(np.einsum("id,id->i", planes, self.lifted[start]) < -1e3 * self.tol):
            return None
        return start[_OTHERS], _SIMPLEX_PARTNERS, planes

    def nearest(self):
        """The plane [n, b] of the facet nearest the origin."""
        return self.planes[int(np.argmin(self.planes[:self.count, 6]))]

    def _grow(self, need):
        capacity = max(need, 2 * len(self.planes))
        for name in ("vertices", "partners", "planes"):
            array = getattr(self, name)
            grown = np.empty((capacity,) + array.shape[1:], dtype=array.dtype)
            grown[:self.count] = array[:self.count]
            setattr(self, name, grown)

    def add(self, j):
        """Adds wrench j (beyond the hull): the facets it sees, or lies on, are replaced by
        facets joining it to their horizon."""
        c = self.count
        distance = self.planes[:c] @ self.lifted[j]
        # A point on a facet's plane replaces it too. (The planes are finite or gone, b = inf:
        # no distance is NaN. And take, not fancy indexing: the same rows at a third to a
        # quarter of the cost.)
        seen = (distance >= -self.tol).nonzero()[0]
        around = self.partners.take(seen, axis=0)
        # The horizon: slots (6 × row + k) of seen facets whose partner is in a hidden one.
        horizon = (distance.take(around // 6) < -self.tol).ravel().nonzero()[0]
        facing = around.take(horizon)  # 6 g + t: g's slot t faces back
        row, k = np.divmod(horizon, 6)
        f, g = seen.take(row), facing // 6
        h = len(f)
        if c + h > len(self.planes):
            self._grow(c + h)
        # New facet i (row c + i) is f's corners with corner k replaced by j: its slot k (flat,
        # slot[i] of the new rows) is the horizon ridge.
        slot = _places(6 * h)[::6] + k
        vertices = self.vertices[c:c + h]  # (written in place: mode="clip" takes unbuffered)
        self.vertices.take(f, axis=0, out=vertices, mode="clip")
        # f and g share only the horizon ridge: their corners off it differ (the same corners
        # would be a simplex folded flat, g naming f twice: rounding broke the hull).
        if (self.vertices.ravel().take(facing) == vertices.ravel().take(slot)).any():
            raise _Inconsistent("a facet beyond the horizon faces back twice")
        vertices.ravel()[slot] = j
        pair = np.concatenate((g, f))
        parents = self.planes.take(pair, axis=0).reshape(2, h, 7)
        parents *= distance.take(pair).reshape(2, h)[::-1, :, None]  # d_f P_g, d_g P_f
        planes = np.subtract(parents[0], parents[1], out=self.planes[c:c + h])
        planes /= np.sqrt(np.einsum("ij,ij->i", planes[:, :6], planes[:, :6]))[:, None]
        corners = self.lifted.take(vertices, axis=0)
        residual = np.abs(np.einsum("hkd,hd->hk", corners, planes))
        if h and not residual.max() <= self.tol:  # (a NaN fails too)
            # Where f and g are nearly one plane their combination is lost to rounding: the
            # plane through the facet's own corners instead.
            off = ~(residual.max(axis=1) <= self.tol)
            planes[off] = self._plane_through(corners[off], k[off])
        partner = self.partners.reshape(-1)  # a view: each slot's partner, flat
        partner[facing] = new = 6 * c + slot  # across the horizon: each slot names the other
        partner[new] = facing
        # The new facets meet each other across the ridges through j: pair them by key. Each
        # key's low bits are replaced by its slot's place (row * 6 + slot), so that one sort
        # of the keys puts the two slots of a ridge side by side and says which they are.
        labels = self.labels.take(vertices)
        keys = (np.einsum("ij->i", labels)[:, None] - labels).ravel()
        keys[slot] = _NOT_A_KEY  # the ridge on the horizon, met above: sorted last
        bits = (6 * h).bit_length()
        place = (1 << bits) - 1
        keys &= ~place
        keys |= _places(6 * h)
        keys.sort()
        ordered = keys[:5 * h]
        # Paired keys differ in their low bits only.
        if h % 2 or h and (ordered[0::2] ^ ordered[1::2]).max() > place:
            raise _Inconsistent("the new facets do not close up")
        ordered &= place
        ordered += 6 * c
        partner[ordered] = ordered.take(_swapped(5 * h))  # each slot names the other
        self.planes[seen, 6] = np.inf
        self.count = c + h

    def _plane_through(self, corners, k, inside=None):
        """[n, b] of the planes through each facet's corners (lifted, (h, 6, 7)), n pointing
        away from `inside` (a point, or one per facet; by default one inside the hull)."""
        h = len(corners)
        new = corners[np.arange(h), k, :6]
        edges = corners[..., :6] - new[:, None, :]
        # Row k (corner k less itself) is replaced by a direction the outward normal has a
        # positive part along: from the inside point to corner k.
        edges[np.arange(h), k] = new - (self.inside if inside is None else inside)
        rhs = np.zeros((h, 6, 1))
        rhs[np.arange(h), k] = 1.0
        try:
            normals = np.linalg.solve(edges, rhs)[..., 0]
        except np.linalg.LinAlgError:
            raise _Inconsistent("a new facet with no volume") from None
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        planes = np.hstack([normals, np.einsum("hd,hd->h", normals, new)[:, None]])
        if not np.abs(np.einsum("hkd,hd->hk", corners, planes)).max() <= self.tol:
            raise _Inconsistent("a new facet with no volume")
        return planes

    def is_hull_of(self, members, tol):
        """Whether every member lies beneath every facet's plane (within tol): the facets,
        closed as `add` keeps them and through their own corners, are then the members'
        hull."""
        live = np.isfinite(self.planes[:self.count, 6]).nonzero()[0]
        lifted = self.lifted[members].T
        for begin in range(0, len(live), _CHUNK):
            if not (self.planes.take(live[begin:begin + _CHUNK], axis=0) @ lifted).max() <= tol:
                return False  # (NaN fails too)
        return True


def _expanding_epsilon(points, start, scale, flat=lambda: False):
    """Epsilon by the expanding hull: each round adds the support point of the nearest facet,
    until that facet's plane supports every wrench."""
    in_hull = np.zeros(len(points), dtype=bool)
    in_hull[start] = True
    hull = _ExpandingHull(points, start, _SEEN * scale, flat)
    tol = _SUPPORTED * scale
    for _ in range(len(points)):
        plane = hull.nearest()
        reach = points @ plane[:6]
        j = int(np.argmax(reach))
        if reach[j] <= plane[6] + tol:
            if not hull.is_hull_of(in_hull, tol):
                raise _Inconsistent("the facets are not the hull of their corners")
            return float(max(plane[6], 0.0))
        if in_hull[j]:
            raise _Inconsistent("a corner of the hull lies beyond one of its facets")
        hull.add(j)
        in_hull[j] = True
    raise _Inconsistent("every wrench added and still a wrench beyond")


def _inner_hull(points) -> ConvexHull:
    try:
        return ConvexHull(points, qhull_options=_UNMERGED)
    except QhullError:
        return ConvexHull(points)  # the default options merge what Q0 could not triangulate


def _rebuilt_epsilon(points, start, tol, batch=8):
    """Epsilon by inner hulls Qhull builds afresh each round, adding the support points of
    the `batch` nearest facets (8: fewer points join Q than with 16 and real grasps' rounds
    ran faster; README, "Speed")."""
    in_hull = np.zeros(len(points), dtype=bool)
    in_hull[start] = True
    # Each round builds Q afresh. Qhull's incremental mode (ConvexHull(incremental=True) with
    # add_points) can meet an internal error (qh_matchdupridge) outside scipy's error guard,
    # and Qhull then exits the whole process (status 7; a test holds such a wrench set).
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
        beyond = reach[best, np.arange(k)] > offsets[nearest] + tol
        new = np.unique(best[beyond])
        new = new[~in_hull[new]]
        if not beyond[0] or len(new) == 0:
            # The nearest facet's plane supports the whole hull: epsilon is its offset.
            return float(max(offsets[nearest[0]], 0.0))
        in_hull[new] = True
        hull = _inner_hull(points[in_hull])


def support_epsilon(wrenches) -> float:
    """Epsilon by growing an inner hull Q until its nearest facet supports the whole hull:
    the expanding hull, or, where rounding breaks its structure, hulls Qhull rebuilds each
    round (and the full hull where Qhull refuses those)."""
    points = _distinct(np.asarray(wrenches, dtype=float))
    if points is None:
        return 0.0
    # The flat test (an SVD, the dearest call of a grasp whose caches are cold) is asked only
    # where its answer matters: before Qhull sees the points, and where epsilon comes out
    # small enough to be a flat set's. Elsewhere the value is what it would be after it.
    flat = functools.cache(lambda: _flat(points))
    scale = float(np.abs(points).max())
    start = _start(points)
    try:
        try:
            epsilon = _expanding_epsilon(points, start, scale, flat)
        except _Inconsistent:
            if flat():
                return 0.0
            epsilon = _rebuilt_epsilon(points, start, 1e-12 * scale)
    except _Flat:
        return 0.0
    except QhullError:
        if flat():
            return 0.0
        epsilon = _full_hull_epsilon(points)
    if epsilon <= _NOT_FLAT_ABOVE * max(1.0, scale) and flat():
        return 0.0
    return epsilon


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
