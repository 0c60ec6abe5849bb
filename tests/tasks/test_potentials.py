"""Potentials: finite-difference checks, the union's zero set, shapes and validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from shoal.envs.tasks.potentials import (
    AttitudeRegion,
    Boundary,
    ConstantScale,
    EdgeSlots,
    IntersectionPotential,
    ScaledPotential,
    SmoothScale,
    UnionPotential,
    scaled,
    squared_hinge,
    wrap_angle,
)
from shoal.envs.tasks.regions import Box, Complement, Ellipsoid, PlanarCircle, Slab, Sphere

SETTINGS = settings(max_examples=30, deadline=None)
H_GRAD = 1e-6
H_HESS = 1e-5
MARGIN = 1e-3  # keep points this far (in metres, first order) from the hinge kinks


def points(shape: tuple[int, ...], lim: float = 2.5) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, shape, elements=st.floats(-lim, lim, width=64))


def fd(fun, x: np.ndarray, h: float) -> np.ndarray:
    """Central differences along the last axis of ``x`` (every point perturbed at once)."""
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        cols.append((fun(x + e) - fun(x - e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


def assert_close(
    analytic: np.ndarray, numeric: np.ndarray, rtol: float = 1e-5, roundoff: float = 0.0
) -> None:
    """``roundoff``: the round-off of the differenced function, ``eps |f| / h``."""
    scale = max(1.0, float(np.max(np.abs(analytic), initial=0.0)))
    np.testing.assert_allclose(analytic, numeric, rtol=rtol, atol=1e-6 * scale + 100 * roundoff)


def roundoff(values: np.ndarray, h: float) -> float:
    return float(np.finfo(float).eps * np.max(np.abs(values), initial=0.0) / h)


def far_from_kink(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``|f| / |grad f| > MARGIN`` for hinge arguments ``f (...)`` with gradients ``(..., 3)``."""
    return np.abs(f) > MARGIN * np.maximum(np.linalg.norm(g, axis=-1), 1e-12)


def check_potential(potential, x: np.ndarray, mask: np.ndarray) -> None:
    """Gradient vs differences of P, Hessian vs differences of the gradient, at ``mask``."""
    p, g, h = potential(x)
    assert g.shape == x.shape and h.shape == (*x.shape, 3)
    assert_close(g, fd(lambda y: potential(y)[0], x, H_GRAD), roundoff=roundoff(p, H_GRAD))
    assume(mask.any())
    hess_fd = fd(lambda y: potential(y)[1], x, H_HESS)
    assert_close(h[mask], hess_fd[mask], roundoff=roundoff(g, H_HESS))


def boundary_mask(b: Boundary, x: np.ndarray) -> np.ndarray:
    f, g, _ = b.outer.components(x)
    ok = np.all(far_from_kink(f, g), axis=-1)
    return ok & far_from_kink(b.inner.value(x), b.inner.grad(x))


# --------------------------------------------------------------------------- fixtures

SPHERE_SHELL = Boundary.sphere_shell(1.0, 0.1, k_out=2.0, k_in=3.0)
ELLIPSOID_SHELL = Boundary.ellipsoid_shell((1.6, 1.2, 0.9), 0.1, k_out=2.0, k_in=1.5)
ELLIPSOID_CENTER = np.array([0.5, 0.0, 0.0])
SLOTS = np.array(
    [
        [0.0, 0.0, -1.0],  # top of the sphere
        [0.0, 0.0, 1.0],  # bottom of the sphere
        ELLIPSOID_CENTER + np.array([1.6, 0.0, 0.0]),  # tip of the ellipsoid
        ELLIPSOID_CENTER + np.array([0.0, 1.2, 0.0]),  # side of the ellipsoid
    ]
)
EDGE = EdgeSlots(SLOTS, kappa=(0.15, 0.15, 0.15), k_d=2.5)
UNION = UnionPotential(
    (SPHERE_SHELL, ELLIPSOID_SHELL), EDGE, boundary_centers=[np.zeros(3), ELLIPSOID_CENTER]
)


def union_mask(u: UnionPotential, x: np.ndarray) -> np.ndarray:
    ok = np.ones(x.shape[:-1], dtype=bool)
    for b, c in zip(u.boundaries, np.asarray(u.boundary_centers), strict=True):
        ok &= boundary_mask(b, x - c)
    if u.slots is not None:
        f = u.slots.values(x)
        df = np.abs(x - np.asarray(u.slots.slots)) / np.asarray(u.slots.kappa)
        ok &= np.all(np.abs(f) > MARGIN * np.maximum(df, 1e-12), axis=-1)
    return ok


# --------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize(
    "boundary",
    [
        SPHERE_SHELL,
        ELLIPSOID_SHELL,
        Boundary.sphere_shell(0.8, 0.0, 1.0, 1.0, normalized=False),
        Boundary(Box((1.0, 0.5, 0.8)), Sphere(0.3), 4.0, 2.0),
        Boundary(Slab((0.0, 0.0, 1.0), -0.5, 0.5), Ellipsoid((0.5, 0.5, 0.2)), 1.0, 7.0),
    ],
    ids=["sphere", "ellipsoid", "sphere-raw", "box-sphere", "slab-ellipsoid"],
)
@SETTINGS
@given(x=points((8, 3)))
def test_boundary_derivatives(boundary: Boundary, x: np.ndarray) -> None:
    check_potential(boundary.potential, x, boundary_mask(boundary, x))
    # the first-order path (RL observations and rewards) gives the same value and gradient
    p, g, _ = boundary.potential(x, hessian=True)
    p1, g1, h1 = boundary.potential(x, hessian=False)
    assert h1 is None
    np.testing.assert_allclose(p1, p, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(g1, g, rtol=1e-12, atol=1e-14)


def test_boundary_terms_follow_a7_a8() -> None:
    b = Boundary.sphere_shell(1.0, 0.2, k_out=2.0, k_in=3.0)
    inside_inner = np.array([0.0, 0.0, 0.5])  # f_IN = (0.25 - 0.81) / 1.8 < 0
    f_in = (0.25 - 0.81) / 1.8
    np.testing.assert_allclose(b.potential(inside_inner)[0], 1.5 * f_in**2)
    outside = np.array([2.0, 0.0, 0.0])  # f_OUT = (4 - 1.21) / 2.2
    np.testing.assert_allclose(b.potential(outside)[0], 1.0 * ((4 - 1.21) / 2.2) ** 2)
    on_shell = np.array([0.0, 1.0, 0.0])
    assert b.potential(on_shell)[0] == 0.0 and b.contains(on_shell)
    assert not b.contains(inside_inner) and not b.contains(outside)
    outer, inner = b.outer, b.inner
    assert isinstance(outer, Sphere) and isinstance(inner, Sphere)
    assert (outer.radius, inner.radius) == pytest.approx((1.1, 0.9))
    e = Boundary.ellipsoid_shell((1.0, 2.0, 3.0), 0.5, 1.0, 1.0)
    assert isinstance(e.outer, Ellipsoid) and isinstance(e.inner, Ellipsoid)
    assert e.outer.semi_axes == pytest.approx((1.25, 2.25, 3.25))
    assert e.inner.semi_axes == pytest.approx((0.75, 1.75, 2.75))


@SETTINGS
@given(x=points((6, 4, 3)))
def test_edge_slot_derivatives(x: np.ndarray) -> None:
    for slots in (EDGE, EdgeSlots(SLOTS, (0.1, 0.3, 0.2), 1.0, normalized=False)):
        f = slots.values(x)
        assert f.shape == x.shape
        df = np.abs(x - SLOTS) / np.asarray(slots.kappa)
        mask = np.all(np.abs(f) > MARGIN * np.maximum(df, 1e-12), axis=-1)
        check_potential(slots.potential, x, mask)


def test_edge_slot_zero_inside_its_box_only() -> None:
    x = SLOTS + np.array([0.1, -0.1, 0.05])  # inside every box (kappa = 0.15)
    p, g, _ = EDGE.potential(x)
    np.testing.assert_array_equal(p, 0.0)
    np.testing.assert_array_equal(g, 0.0)
    assert EDGE.contains(x).all()
    swapped = SLOTS[[1, 0, 3, 2]]
    assert (EDGE.potential(swapped)[0] > 0).all()
    # [A 36], raw choice: f = (d - c)^2 - kappa^2 per axis
    raw = EdgeSlots(SLOTS, (0.1, 0.2, 0.3), k_d=2.0, normalized=False)
    y = SLOTS + np.array([0.5, 0.0, 0.0])
    np.testing.assert_allclose(raw.potential(y)[0], (0.25 - 0.01) ** 2)


@SETTINGS
@given(x=points((6, 4, 3)))
def test_union_derivatives_two_boundaries_four_slots(x: np.ndarray) -> None:
    check_potential(UNION.potential, x, union_mask(UNION, x))


@SETTINGS
@given(x=points((6, 4, 3)))
def test_union_derivatives_three_boundaries(x: np.ndarray) -> None:
    band = Boundary(Slab((0.0, 0.0, 1.0), 0.2, 0.6), Sphere(0.4), 1.0, 1.0)
    u = UnionPotential(
        (SPHERE_SHELL, ELLIPSOID_SHELL, band),
        EDGE,
        boundary_centers=[[0.0, 0.0, 0.0], ELLIPSOID_CENTER, [0.0, 0.3, 0.0]],
    )
    check_potential(u.potential, x, union_mask(u, x))
    p_t, grad, _, per = u.evaluate(x, hessian=True)
    p_t1, grad1, hess1, per1 = u.evaluate(x, hessian=False)
    assert hess1 is None
    for a, b in ((p_t1, p_t), (grad1, grad), (per1, per)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


@SETTINGS
@given(x=points((6, 3)))
def test_union_without_slots_derivatives(x: np.ndarray) -> None:
    u = UnionPotential((SPHERE_SHELL, ELLIPSOID_SHELL))
    check_potential(u.potential, x, union_mask(u, x))
    assert u.per_boundary(x).shape == (6, 2)


def test_union_zero_exactly_on_a_boundary_slot() -> None:
    p_t, g, _ = UNION.potential(SLOTS)  # every vehicle on its own slot, on its shell
    np.testing.assert_array_equal(p_t, 0.0)
    np.testing.assert_array_equal(g, 0.0)
    # small moves that stay inside the shell and the slot box keep it zero
    tangent = np.array([[0.05, 0.05, 0.0], [-0.05, 0.05, 0.0], [0.0, 0.05, 0.03], [0.05, 0.0, 0.0]])
    moved = SLOTS + tangent
    assert np.all(UNION.per_boundary(moved).min(axis=-1) == 0.0)
    np.testing.assert_array_equal(UNION.potential(moved)[0], 0.0)
    # off the shell (radially out or in) but inside the slot box: positive
    radial = SLOTS - np.array([[0, 0, 0], [0, 0, 0], ELLIPSOID_CENTER, ELLIPSOID_CENTER])
    for factor in (1.08, 0.92):  # out of the outer / into the inner region
        off = SLOTS + (factor - 1.0) * radial
        assert EDGE.contains(off).all()
        assert (UNION.potential(off)[0] > 0).all()
    # on a shell but in another vehicle's slot: positive
    assert (UNION.potential(SLOTS[[1, 0, 3, 2]])[0] > 0).all()
    # far away: positive, and P_T is the product of the per-boundary factors
    far = SLOTS + 3.0
    np.testing.assert_allclose(UNION.potential(far)[0], UNION.per_boundary(far).prod(-1))
    assert (UNION.potential(far)[0] > 0).all()


@SETTINGS
@given(noise=points((6, 4, 3), lim=0.25))
def test_union_zero_iff_one_boundary_satisfied(noise: np.ndarray) -> None:
    x = SLOTS + noise
    p_t = UNION.potential(x)[0]
    in_slot = EDGE.contains(x)
    on_any = np.zeros(x.shape[:-1], dtype=bool)
    for b, c in zip(UNION.boundaries, np.asarray(UNION.boundary_centers), strict=True):
        on_any |= b.contains(x - c)
    np.testing.assert_array_equal(p_t == 0.0, in_slot & on_any)
    assert np.all(p_t >= 0.0)


def test_union_gradient_is_a18_product_rule() -> None:
    x = np.random.default_rng(7).uniform(-2, 2, size=(3, 4, 3))
    p_s, g_s, _ = SPHERE_SHELL.potential(x)
    p_e, g_e, _ = ELLIPSOID_SHELL.potential(x - ELLIPSOID_CENTER)
    p_d, g_d, _ = EDGE.potential(x)
    p1, p2 = p_s + p_d, p_e + p_d
    want = (g_s + g_d) * p2[..., None] + (g_e + g_d) * p1[..., None]
    np.testing.assert_allclose(UNION.potential(x)[1], want, rtol=1e-12)
    np.testing.assert_allclose(UNION.per_boundary(x), np.stack([p1, p2], -1), rtol=1e-12)


# --------------------------------------------------------------------------- intersection

INTERSECTION = IntersectionPotential(
    ((0.8, Sphere(0.18)), (0.2, Sphere(0.20)), (0.5, Complement(Sphere(0.1)))),
)
EE_INTERSECTION = IntersectionPotential(
    ((0.8, PlanarCircle(0.20)), (0.2, PlanarCircle(0.25)), (1.0, Box((0.3, 0.3, 0.3)))),
    centers=[[0.69, 0.0, -0.05], [0.69, 0.0, -0.05], [0.7, 0.0, 0.0]],
)


def intersection_mask(ip: IntersectionPotential, x: np.ndarray) -> np.ndarray:
    ok = np.ones(x.shape[:-1], dtype=bool)
    for (_, r), c in zip(ip.terms, np.asarray(ip.centers), strict=True):
        f, g, _ = r.components(x - c)
        ok &= np.all(far_from_kink(f, g), axis=-1)
    return ok


@pytest.mark.parametrize("ip", [INTERSECTION, EE_INTERSECTION], ids=["spheres", "circles-box"])
@SETTINGS
@given(x=points((8, 3), lim=0.6))
def test_intersection_derivatives(ip: IntersectionPotential, x: np.ndarray) -> None:
    x = x + np.asarray(ip.centers)[0]
    check_potential(ip.potential, x, intersection_mask(ip, x))
    np.testing.assert_array_equal(ip.error(x), ip.potential(x)[1])


def test_intersection_is_b45_weighted_sum() -> None:
    x = np.array([[0.3, 0.0, 0.0], [0.19, 0.0, 0.0], [0.15, 0.0, 0.0], [0.05, 0.0, 0.0]])
    f1 = (x[:, 0] ** 2 - 0.18**2) / 0.36
    f2 = (x[:, 0] ** 2 - 0.20**2) / 0.40
    f3 = -(x[:, 0] ** 2 - 0.1**2) / 0.2
    want = 0.4 * np.maximum(f1, 0) ** 2 + 0.1 * np.maximum(f2, 0) ** 2
    want += 0.25 * np.maximum(f3, 0) ** 2
    np.testing.assert_allclose(INTERSECTION.potential(x)[0], want)
    np.testing.assert_array_equal(INTERSECTION.contains(x), [False, False, True, False])
    assert INTERSECTION.potential(x[2])[0] == 0.0


# --------------------------------------------------------------------------- attitude


@SETTINGS
@given(x=points((8, 3), lim=0.5))
def test_attitude_derivatives(x: np.ndarray) -> None:
    for att in (AttitudeRegion(k=3.0), AttitudeRegion(1.0, (0.1, 0.2, 0.05), normalized=False)):
        kappa = np.asarray(att.kappa)
        f = (x * x - kappa**2) / (2 * kappa)
        df = np.abs(x) / kappa
        mask = np.all(np.abs(f) > MARGIN * np.maximum(df, 1e-12), axis=-1)
        check_potential(att.potential, x, mask)


def test_attitude_zero_within_tolerance() -> None:
    att = AttitudeRegion(k=2.0)
    assert att.kappa == (0.1, 0.1, 0.1)
    inside = np.array([0.09, -0.1, 0.0])
    assert att.potential(inside)[0] == 0.0 and att.contains(inside)
    out = np.array([0.3, 0.0, 0.0])
    np.testing.assert_allclose(att.potential(out)[0], ((0.09 - 0.01) / 0.2) ** 2)


@settings(max_examples=100, deadline=None)
@given(a=hnp.arrays(np.float64, (16,), elements=st.floats(-50.0, 50.0, width=64)))
def test_wrap_angle(a: np.ndarray) -> None:
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-9)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-9)
    assert wrap_angle(np.pi) == np.pi and wrap_angle(-np.pi) == np.pi
    assert wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)


# --------------------------------------------------------------------------- scaling

SCALE = SmoothScale(start=(1.0, 1.0, 1.0), end=(2.0, 0.5, 1.5), t_f=10.0)


@pytest.mark.parametrize("t", [0.0, 2.5, 5.0, 9.0, 12.0])
@settings(max_examples=15, deadline=None)
@given(x=points((5, 4, 3), lim=1.5))
def test_scaled_union_derivatives(t: float, x: np.ndarray) -> None:
    sp = scaled(UNION, SCALE)
    s, s_dot = SCALE(t)

    def pot(y):
        return sp.potential(y, t)

    mask = union_mask(UNION, s * x)
    check_potential(pot, x, mask)
    # explicit time derivatives at fixed d
    dt = 1e-5
    ev = sp.evaluate(x, t)
    p_t_fd = (sp.potential(x, t + dt)[0] - sp.potential(x, t - dt)[0]) / (2 * dt)
    g_t_fd = (sp.potential(x, t + dt)[1] - sp.potential(x, t - dt)[1]) / (2 * dt)
    assert_close(ev.P_t, p_t_fd, roundoff=roundoff(ev.P, dt))
    # grad_t involves the Hessian: compare away from the kinks
    assert_close(ev.grad_t[mask], g_t_fd[mask], roundoff=roundoff(ev.grad, dt))
    np.testing.assert_array_equal(sp.time_derivatives(x, t)[1], ev.grad_t)
    if t >= 10.0:
        np.testing.assert_array_equal(s_dot, 0.0)


def test_scaled_identity_and_constant_scale() -> None:
    x = np.random.default_rng(1).uniform(-2, 2, size=(3, 4, 3))
    ident = ScaledPotential(UNION.potential, ConstantScale((1.0, 1.0, 1.0)))
    for a, b in zip(ident.potential(x, 3.0), UNION.potential(x), strict=True):
        np.testing.assert_array_equal(a, b)
    p_t, g_t = ident.time_derivatives(x, 3.0)
    np.testing.assert_array_equal(p_t, 0.0)
    np.testing.assert_array_equal(g_t, 0.0)
    # S = diag(s): P(d) = P0(S d), grad = S g0(S d)  [A 31]
    s = np.array([2.0, 1.0, 0.5])
    sp = scaled(SPHERE_SHELL, ConstantScale(s))
    y = x[:, 0]
    p0, g0, _ = SPHERE_SHELL.potential(s * y)
    p, g, _ = sp.potential(y, 0.0)
    np.testing.assert_allclose(p, p0)
    np.testing.assert_allclose(g, s * g0)


def test_smooth_scale_endpoints() -> None:
    s0, sd0 = SCALE(0.0)
    s1, sd1 = SCALE(10.0)
    np.testing.assert_allclose(s0, (1.0, 1.0, 1.0))
    np.testing.assert_allclose(s1, (2.0, 0.5, 1.5))
    np.testing.assert_allclose(sd0, 0.0)
    np.testing.assert_allclose(sd1, 0.0, atol=1e-15)


# --------------------------------------------------------------------------- shapes


def test_batched_matches_single_calls() -> None:
    x = np.random.default_rng(5).uniform(-2, 2, size=(3, 4, 3))
    p, g, h = UNION.potential(x)
    pl = UNION.per_boundary(x)
    assert p.shape == (3, 4) and g.shape == (3, 4, 3) and h.shape == (3, 4, 3, 3)
    assert pl.shape == (3, 4, 2)
    for b in range(3):
        pb, gb, hb = UNION.potential(x[b])
        np.testing.assert_allclose(pb, p[b], rtol=1e-14)
        np.testing.assert_allclose(gb, g[b], rtol=1e-14)
        np.testing.assert_allclose(hb, h[b], rtol=1e-14)
    for i in range(4):  # one vehicle at a time through a single-slot union
        single = UnionPotential(
            UNION.boundaries,
            EdgeSlots(SLOTS[i : i + 1], EDGE.kappa, EDGE.k_d),
            UNION.boundary_centers,
        )
        for b in range(3):
            pi, gi, hi = single.potential(x[b, i : i + 1])
            np.testing.assert_allclose(pi[0], p[b, i], rtol=1e-14)
            np.testing.assert_allclose(gi[0], g[b, i], rtol=1e-14)
            np.testing.assert_allclose(hi[0], h[b, i], rtol=1e-14)
    for obj in (SPHERE_SHELL, INTERSECTION, AttitudeRegion(1.0)):
        pb, gb, hb = obj.potential(x)
        for b in range(3):
            for i in range(4):
                ps, gs, hs = obj.potential(x[b, i])
                np.testing.assert_allclose(ps, pb[b, i], rtol=1e-14)
                np.testing.assert_allclose(gs, gb[b, i], rtol=1e-14)
                np.testing.assert_allclose(hs, hb[b, i], rtol=1e-14)


def test_squared_hinge_lower_side() -> None:
    f = np.array([[-2.0, 1.0]])
    g = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    h = np.zeros((1, 2, 3, 3))
    p, gr, _ = squared_hinge(f, g, h, 2.0, lower=True)
    np.testing.assert_allclose(p, [4.0])
    np.testing.assert_allclose(gr, [[-4.0, 0.0, 0.0]])


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Boundary(Sphere(1.0), Sphere(0.9), 0.0, 1.0), "Boundary.k_out"),
        (lambda: Boundary(Sphere(1.0), Sphere(0.9), 1.0, -1.0), "Boundary.k_in"),
        (lambda: Boundary(Sphere(1.0), Sphere(0.9), np.nan, 1.0), "Boundary.k_out"),
        (lambda: Boundary("ball", Sphere(0.9), 1.0, 1.0), "Boundary.outer"),
        (lambda: Boundary(Sphere(1.0), None, 1.0, 1.0), "Boundary.inner"),
        (lambda: Boundary.sphere_shell(1.0, 2.0, 1.0, 1.0), "thickness"),
        (lambda: Boundary.sphere_shell(1.0, -0.1, 1.0, 1.0), "thickness"),
        (lambda: Boundary.sphere_shell(0.0, 0.1, 1.0, 1.0), "radius"),
        (lambda: Boundary.ellipsoid_shell((1.0, 0.2, 1.0), 0.5, 1.0, 1.0), "thickness"),
        (lambda: Boundary.ellipsoid_shell((1.0, 1.0), 0.1, 1.0, 1.0), "semi_axes"),
        (lambda: EdgeSlots(np.zeros((4, 2)), (0.1, 0.1, 0.1), 1.0), "EdgeSlots.slots"),
        (lambda: EdgeSlots(np.zeros(3), (0.1, 0.1, 0.1), 1.0), "EdgeSlots.slots"),
        (lambda: EdgeSlots([[0, 0, np.inf]], (0.1, 0.1, 0.1), 1.0), "EdgeSlots.slots"),
        (lambda: EdgeSlots(SLOTS, (0.1, 0.0, 0.1), 1.0), "EdgeSlots.kappa"),
        (lambda: EdgeSlots(SLOTS, (0.1, 0.1, 0.1), 0.0), "EdgeSlots.k_d"),
        (lambda: UnionPotential(()), "UnionPotential.boundaries"),
        (lambda: UnionPotential((Sphere(1.0),)), "UnionPotential.boundaries"),
        (lambda: UnionPotential((SPHERE_SHELL,), slots="x"), "UnionPotential.slots"),
        (
            lambda: UnionPotential((SPHERE_SHELL,), boundary_centers=np.zeros((2, 3))),
            "UnionPotential.boundary_centers",
        ),
        (lambda: IntersectionPotential(()), "IntersectionPotential.terms"),
        (lambda: IntersectionPotential(((0.0, Sphere(1.0)),)), "IntersectionPotential.terms"),
        (lambda: IntersectionPotential(((1.0, "ball"),)), "IntersectionPotential.terms"),
        (lambda: IntersectionPotential((1.0,)), "IntersectionPotential.terms"),
        (
            lambda: IntersectionPotential(((1.0, Sphere(1.0)),), centers=np.zeros((1, 2))),
            "IntersectionPotential.centers",
        ),
        (lambda: AttitudeRegion(k=0.0), "AttitudeRegion.k"),
        (lambda: AttitudeRegion(k=1.0, kappa=(0.1, -0.1, 0.1)), "AttitudeRegion.kappa"),
        (lambda: AttitudeRegion(k=1.0, kappa=(0.1, 0.1)), "AttitudeRegion.kappa"),
        (lambda: ConstantScale((1.0, 0.0, 1.0)), "ConstantScale.s"),
        (lambda: SmoothScale((1.0, 1.0, 1.0), (1.0, -1.0, 1.0), 5.0), "SmoothScale.start"),
        (lambda: SmoothScale((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.0), "SmoothScale.t_f"),
        (lambda: ScaledPotential(UNION.potential, 3.0), "ScaledPotential.scale"),
        (lambda: ScaledPotential(None, SCALE), "ScaledPotential.base"),
    ],
)
def test_invalid_parameters_raise(build, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.").replace("[", r"\[")):
        build()


@pytest.mark.parametrize(
    "call",
    [
        lambda x: SPHERE_SHELL.potential(x),
        lambda x: EDGE.potential(x),
        lambda x: UNION.potential(x),
        lambda x: UNION.per_boundary(x),
        lambda x: INTERSECTION.potential(x),
        lambda x: AttitudeRegion(1.0).potential(x),
        lambda x: scaled(UNION, SCALE).potential(x, 1.0),
    ],
)
def test_wrong_last_axis_raises(call) -> None:
    with pytest.raises(ValueError, match=r"shape \(\.\.\., "):
        call(np.zeros((2, 4, 2)))


def test_wrong_vehicle_axis_raises() -> None:
    with pytest.raises(ValueError, match="N = 4 vehicles"):
        UNION.potential(np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="N = 4 vehicles"):
        EDGE.potential(np.zeros(3))
