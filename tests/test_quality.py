"""The Ferrari–Canny epsilon: cases worked out by hand, and agreement with the full hull."""

import numpy as np
import pytest

from grasp.quality import (ferrari_canny, hull_epsilon, primitive_wrenches, random_contacts,
                           spread_contacts, support_epsilon)


def test_unit_cross_polytope_gives_one_over_root_six():
    """The 12 wrenches ±e_i: the hull's facets are x·s = 1 for sign vectors s, at 1/√6."""
    wrenches = np.vstack([np.eye(6), -np.eye(6)])
    assert support_epsilon(wrenches) == pytest.approx(1 / np.sqrt(6), abs=1e-12)
    assert hull_epsilon(wrenches) == pytest.approx(1 / np.sqrt(6), abs=1e-12)
    # Shifted off the origin, the origin is outside: not a grasp.
    assert support_epsilon(wrenches + 2.0) == 0.0 and hull_epsilon(wrenches + 2.0) == 0.0


def test_frictionless_contacts_on_two_opposite_faces_give_zero():
    points = [[0.03, 0, 0.05], [-0.03, 0, 0.05], [0.03, 0.01, 0.02], [-0.03, -0.01, 0.08]]
    normals = [[-1, 0, 0], [1, 0, 0], [-1, 0, 0], [1, 0, 0]]
    assert ferrari_canny(points, normals, [0, 0, 0.05], 0.0) == 0.0


def test_two_hard_contacts_give_zero():
    """With friction, two contacts still cannot resist a torque about the line through them."""
    points = [[0.03, 0, 0.05], [-0.03, 0, 0.05]]
    normals = [[-1, 0, 0], [1, 0, 0]]
    assert ferrari_canny(points, normals, [0, 0, 0.05], 0.8) == 0.0


def test_two_contact_patches_resist_the_twist_that_two_points_cannot():
    """The same two contacts as above as patches of 5 mm radius (soft fingers): each adds
    [n; (r x n ± (2/3) mu a n) / L], and the pair becomes a grasp."""
    points = [[0.03, 0, 0.05], [-0.03, 0, 0.05]]
    normals = [[-1, 0, 0], [1, 0, 0]]
    wrenches, length = primitive_wrenches(points, normals, [0, 0, 0.05], 0.8,
                                          patch_radii=[0.005, 0.005])
    assert length == pytest.approx(0.03) and wrenches.shape == (2 * 8 + 2 * 2, 6)
    # By hand: r x n = 0 (r along n), twist (2/3) 0.8 0.005 = 0.0026667 N m per N, / L.
    twist = 2 / 3 * 0.8 * 0.005 / 0.03
    np.testing.assert_allclose(wrenches[16], [-1, 0, 0, -twist, 0, 0], atol=1e-12)
    np.testing.assert_allclose(wrenches[18], [-1, 0, 0, twist, 0, 0], atol=1e-12)
    epsilon = ferrari_canny(points, normals, [0, 0, 0.05], 0.8, patch_radii=[0.005, 0.005])
    assert epsilon > 0 and epsilon == pytest.approx(hull_epsilon(wrenches), rel=1e-9)
    # Point contacts (radius 0) are the plain pyramid, unchanged.
    plain, _ = primitive_wrenches(points, normals, [0, 0, 0.05], 0.8)
    np.testing.assert_array_equal(
        primitive_wrenches(points, normals, [0, 0, 0.05], 0.8, patch_radii=[0, 0])[0], plain)
    with pytest.raises(ValueError, match="patch_radii"):
        ferrari_canny(points, normals, [0, 0, 0.05], 0.8, patch_radii=[-0.001, 0.0])


def test_degenerate_finite_input_gives_zero_and_never_raises():
    assert ferrari_canny(np.zeros((0, 3)), np.zeros((0, 3)), [0, 0, 0], 0.5) == 0.0
    # One contact: 8 wrenches that cannot span wrench space.
    assert ferrari_canny([[0.01, 0, 0]], [[-1, 0, 0]], [0, 0, 0], 0.5) == 0.0
    same = np.tile([[0.01, 0.0, 0.0]], (10, 1))
    assert ferrari_canny(same, np.tile([[-1, 0, 0]], (10, 1)), [0, 0, 0], 0.5) == 0.0
    assert ferrari_canny(same, np.zeros((10, 3)), [0, 0, 0], 0.5) == 0.0  # no normals
    # All points at the centre: no torque scale.
    assert ferrari_canny(np.zeros((4, 3)), np.eye(3)[[0, 1, 2, 0]], [0, 0, 0], 0.5) == 0.0


def test_the_flat_test_runs_only_where_its_answer_matters(monkeypatch):
    """A force-closure grasp whose start simplex stands skips the SVD and gets the full hull's
    value; a flat set (one contact's wrenches, two contacts') is still 0, asked once."""
    import grasp.quality as quality

    asked = []
    flat = quality._flat
    monkeypatch.setattr(quality, "_flat", lambda unique: asked.append(1) or flat(unique))
    rng = np.random.default_rng(5)
    skipped = 0
    for _ in range(10):
        points, normals, center, mu = random_contacts(rng, 10)
        wrenches, _ = primitive_wrenches(points, normals, center, mu)
        asked.clear()
        reference = hull_epsilon(wrenches)  # (which asks it once itself)
        asked.clear()
        assert ferrari_canny(points, normals, center, mu) == pytest.approx(reference, abs=1e-9)
        skipped += reference > 1e-3 and not asked
    assert skipped >= 5
    for points, normals in (([[0.01, 0, 0]], [[-1, 0, 0]]),
                            ([[0.01, 0, 0], [-0.01, 0, 0]], [[-1, 0, 0], [1, 0, 0]])):
        asked.clear()
        assert ferrari_canny(points, normals, [0, 0, 0], 0.5) == 0.0
        assert len(asked) == 1


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_infinite_input_raises(bad):
    points = np.array([[0.03, 0, 0.05], [-0.03, 0, 0.05]])
    normals = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    broken = points.copy()
    broken[1, 2] = bad
    with pytest.raises(ValueError, match="points contains NaN or infinite"):
        ferrari_canny(broken, normals, [0, 0, 0], 0.5)
    broken = normals.copy()
    broken[0, 0] = bad
    with pytest.raises(ValueError, match="normals contains NaN or infinite"):
        ferrari_canny(points, broken, [0, 0, 0], 0.5)
    with pytest.raises(ValueError, match="mu"):
        ferrari_canny(points, normals, [0, 0, 0], bad)


def test_agrees_with_the_full_hull_on_random_force_closure_grasps():
    rng = np.random.default_rng(2026)
    checked = 0
    for n in (4, 6, 10, 20):
        for _ in range(15):
            points, normals, center, mu = random_contacts(rng, n)
            wrenches, _ = primitive_wrenches(points, normals, center, mu)
            reference = hull_epsilon(wrenches)
            assert ferrari_canny(points, normals, center, mu) == pytest.approx(reference,
                                                                                abs=1e-9)
            checked += reference > 0
    assert checked > 40  # most of them are force closure


def test_agrees_with_the_full_hull_on_well_spread_grasps():
    # Contacts drawn uniformly on a 4 cm sphere, normals at its centre, mu 0.5: the hull is
    # nearly round, its nearest facet hard to find (the inner hull grows large).
    rng = np.random.default_rng(14)
    for n in (6, 10, 14):
        for _ in range(5):
            points, normals, center, mu = spread_contacts(rng, n)
            assert np.allclose(np.linalg.norm(points, axis=1), 0.04)
            wrenches, _ = primitive_wrenches(points, normals, center, mu)
            reference = hull_epsilon(wrenches)
            assert reference > 0
            assert ferrari_canny(points, normals, center, mu) == pytest.approx(reference,
                                                                               abs=1e-9)


def test_value_is_scale_free_and_grows_with_friction():
    rng = np.random.default_rng(0)
    points, normals, center, mu = random_contacts(rng, 8)
    base = ferrari_canny(points, normals, center, mu)
    assert base > 0
    # Scaling the object scales points and L together: the same epsilon.
    assert ferrari_canny(points * 3, normals, center * 3, mu) == pytest.approx(base, rel=1e-9)
    assert ferrari_canny(points, normals, center, 0.9) > base


def test_default_length_is_the_largest_point_distance():
    points = np.array([[0.03, 0, 0], [0, 0.04, 0], [0, 0, 0.05]])
    _, length = primitive_wrenches(points, -points, [0, 0, 0], 0.5)
    assert length == pytest.approx(0.05)
    _, length = primitive_wrenches(points, -points, [0, 0, 0], 0.5, length=0.2)
    assert length == 0.2


def test_near_degenerate_contact_sets_never_raise():
    """Coplanar, duplicated, opposite-face and rounded contact sets: a value, never an error."""
    rng = np.random.default_rng(5)
    for k in range(200):
        n = int(rng.integers(1, 14))
        points = rng.normal(size=(n, 3)) * 0.03
        normals = rng.normal(size=(n, 3))
        if k % 4 == 1:
            points[:, 2] = 0.0
            normals[:] = [0, 0, 1]
        elif k % 4 == 2:
            points[n // 2:], normals[n // 2:] = points[0], normals[0]
        elif k % 4 == 3:
            points, normals = np.round(points, 3), np.round(normals, 1)
        mu = float(rng.choice([0.0, 0.3, 0.8]))
        epsilon = ferrari_canny(points, normals, [0, 0, 0], mu)
        reference = hull_epsilon(primitive_wrenches(points, normals, [0, 0, 0], mu)[0])
        assert epsilon >= 0 and epsilon == pytest.approx(reference, abs=1e-8)


def test_a_wrench_set_that_made_incremental_qhull_exit_the_process():
    # Met in training: with add_points, Qhull failed inside qh_matchdupridge and called
    # exit(7), ending the whole run. Run in a child, so that a regression fails this test
    # instead of ending pytest.
    import subprocess
    import sys
    from pathlib import Path
    data = Path(__file__).parent / "data" / "qhull_exit_wrenches.npy"
    code = ("import sys, numpy as np; from grasp.quality import support_epsilon, hull_epsilon;"
            f"w = np.load({str(data)!r}); print(support_epsilon(w), hull_epsilon(w))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    support, full = map(float, done.stdout.split())
    assert support == full == 0.0


def test_a_round_qhull_refuses_unmerged_is_built_with_merging(monkeypatch):
    # The fallback's inner hulls are built without pre-merging ("Q0"), which Qhull refuses
    # for some coplanar wrench sets (each contact's pyramid edges lie in one plane); those
    # rounds are built again, the same points, with the default merging, and the value stays
    # the full hull's.
    import grasp.quality as quality
    from scipy.spatial import QhullError
    real_hull, refused, merged = quality.ConvexHull, [], []

    def watched_hull(points, qhull_options=None):
        if qhull_options is None:
            merged.append(len(points))
        try:
            return real_hull(points, qhull_options=qhull_options)
        except QhullError:
            if qhull_options == quality._UNMERGED:
                refused.append(len(points))
            raise

    rng = np.random.default_rng(3)
    for _ in range(20):
        points, normals, center, mu = random_contacts(rng, 10)
        wrenches, _ = primitive_wrenches(points, normals, center, mu)
        usable = quality._usable(wrenches)
        scale = float(np.abs(usable).max())
        with monkeypatch.context() as patch:
            patch.setattr(quality, "ConvexHull", watched_hull)
            epsilon = quality._rebuilt_epsilon(usable, quality._start(usable), 1e-12 * scale)
        assert epsilon == pytest.approx(hull_epsilon(wrenches), abs=1e-9)
    assert refused  # the merged rebuild was exercised, on the refused rounds' points alone
    assert merged == refused and max(merged) < 80


@pytest.mark.parametrize("seed, start_facets", [(1, 7), (11, None)])
def test_the_expanding_hull_grown_by_every_point_is_the_full_hull(seed, start_facets):
    """Points in general position: every facet Qhull finds, and no other, at the same
    offsets; and each facet's neighbour across a ridge shares that ridge's five corners.
    Seed 1 starts from the simplex on 7 support points, seed 11 from Qhull's hull of 10."""
    import grasp.quality as quality
    from scipy.spatial import ConvexHull
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(40, 6))
    start = quality._start(points)
    hull = quality._ExpandingHull(points, start, 1e-12)
    assert len(start) == (7 if start_facets else 10)
    assert hull.count == (start_facets or len(ConvexHull(points[start]).simplices))
    members = np.zeros(len(points), dtype=bool)
    members[start] = True
    for j in np.flatnonzero(~members):
        hull.add(j)
        members[j] = True
    live = np.flatnonzero(np.isfinite(hull.planes[:hull.count, 6]))
    full = ConvexHull(points)
    assert len(live) == len(full.simplices)
    np.testing.assert_allclose(np.sort(hull.planes[live, 6]), np.sort(-full.equations[:, 6]),
                               atol=1e-12)
    assert {tuple(sorted(v)) for v in hull.vertices[live]} == \
        {tuple(sorted(v)) for v in full.simplices}
    for i in live:
        for slot, other in enumerate(hull.neighbours[i]):
            ridge = set(hull.vertices[i]) - {hull.vertices[i][slot]}
            assert other in live and ridge <= set(hull.vertices[other])
    # The slot partners pair the slots: the slot across each ridge names the slot it came from.
    partners = hull.partners[live].ravel()
    assert np.array_equal(hull.partners.ravel()[partners],
                          6 * np.repeat(live, 6) + np.tile(np.arange(6), len(live)))
    assert hull.is_hull_of(members, 1e-12)


def _box_faces(rng, n):
    """Contacts on two opposite faces of a box on a 1 cm grid: many wrenches coplanar."""
    grid = rng.integers(0, 3, size=(n, 2)) * 0.01
    side = rng.integers(0, 2, size=n) * 2 - 1
    points = np.column_stack([side * 0.03, grid])
    normals = np.column_stack([-side, np.zeros((n, 2))]).astype(float)
    return points, normals, np.array([0, 0.01, 0.01]), 0.8


def test_agrees_with_the_full_hull_on_contacts_on_a_boxs_flat_faces():
    rng = np.random.default_rng(2)
    closures = 0
    for _ in range(120):
        points, normals, center, mu = _box_faces(rng, int(rng.integers(3, 21)))
        reference = hull_epsilon(primitive_wrenches(points, normals, center, mu)[0])
        assert ferrari_canny(points, normals, center, mu) == pytest.approx(reference,
                                                                           abs=1e-9)
        closures += reference > 0
    assert closures > 60


def test_where_rounding_breaks_the_expanding_hull_qhull_rounds_give_the_value(monkeypatch):
    import grasp.quality as quality
    rebuilt = []
    real_rebuilt = quality._rebuilt_epsilon

    def counted(*args):
        rebuilt.append(args)
        return real_rebuilt(*args)

    monkeypatch.setattr(quality, "_rebuilt_epsilon", counted)
    # Four contacts on a box's faces whose wrenches the expanding hull folds flat (met in
    # the test above): the check refuses its hull and the Qhull rounds give the value.
    points = [[0.03, 0.02, 0], [-0.03, 0.02, 0.01], [-0.03, 0.02, 0.02], [-0.03, 0.02, 0]]
    normals = [[-1, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0]]
    wrenches, _ = primitive_wrenches(points, normals, [0, 0.01, 0.01], 0.8)
    epsilon = support_epsilon(wrenches)
    assert len(rebuilt) == 1
    assert epsilon == pytest.approx(hull_epsilon(wrenches), abs=1e-9) and epsilon > 0.1
    # A grasp the expanding hull handles: no fallback.
    rng = np.random.default_rng(0)
    wrenches, _ = primitive_wrenches(*spread_contacts(rng, 10))
    assert support_epsilon(wrenches) == pytest.approx(hull_epsilon(wrenches), abs=1e-9)
    assert len(rebuilt) == 1

    # Whatever breaks the expanding hull, the value is the same.
    def broken(self, j):
        raise quality._Inconsistent("broken on purpose")

    monkeypatch.setattr(quality._ExpandingHull, "add", broken)
    assert support_epsilon(wrenches) == pytest.approx(hull_epsilon(wrenches), abs=1e-9)
    assert len(rebuilt) == 2
