"""Region primitives: analytic derivatives against finite differences, shapes, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from shoal.envs.tasks.regions import (
    Box,
    Complement,
    Cylinder,
    Ellipsoid,
    HalfSpace,
    PlanarCircle,
    Region,
    Slab,
    Sphere,
    band_terms,
)

SETTINGS = settings(max_examples=30, deadline=None)
H_GRAD = 1e-6  # central-difference step for gradients (m)
H_HESS = 1e-5  # step for Hessians (differences of the analytic gradient)


def points(n: int = 8, lim: float = 2.5) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, (n, 3), elements=st.floats(-lim, lim, width=64))


def fd(fun, x: np.ndarray, h: float) -> np.ndarray:
    """Central differences along the last axis of ``x``: output ``(..., *out, 3)``."""
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        cols.append((fun(x + e) - fun(x - e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


def assert_close(analytic: np.ndarray, numeric: np.ndarray, rtol: float = 1e-5) -> None:
    scale = max(1.0, float(np.max(np.abs(analytic), initial=0.0)))
    np.testing.assert_allclose(analytic, numeric, rtol=rtol, atol=1e-6 * scale)


REGIONS: list[Region] = [
    Sphere(1.2),
    Sphere(0.7, normalized=False),
    Ellipsoid((1.6, 1.2, 0.9)),
    Ellipsoid((0.4, 1.0, 2.0), normalized=False),
    Slab((0.0, 0.0, 1.0), 0.5, 2.0),
    Slab((1.0, -1.0, 0.5), -0.3, 0.4, normalized=False),
    HalfSpace((0.0, 0.0, -1.0), -1.0),
    Cylinder((-1.0, 0.0, 0.0), (1.0, 0.5, 0.2), 0.3),
    Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 2.0), 0.5, normalized=False),
    PlanarCircle(0.25),
    PlanarCircle(0.5, plane_axes=(0, 1), normalized=False),
    Complement(Sphere(0.9)),
    Complement(Ellipsoid((1.0, 0.5, 0.5))),
]


def _smooth_mask(region: Region, x: np.ndarray) -> np.ndarray:
    """Points where the Hessian is continuous within the finite-difference stencil."""
    inner = region.region if isinstance(region, Complement) else region
    if isinstance(inner, Cylinder):
        t = inner.axial_parameter(x)
        return (np.abs(t) > 1e-3) & (np.abs(t - 1.0) > 1e-3)
    return np.ones(x.shape[:-1], dtype=bool)


@pytest.mark.parametrize("region", REGIONS, ids=lambda r: type(r).__name__)
@SETTINGS
@given(x=points())
def test_gradient_and_hessian_match_finite_differences(region: Region, x: np.ndarray) -> None:
    assert_close(region.grad(x), fd(region.value, x, H_GRAD))
    mask = _smooth_mask(region, x)
    assume(mask.any())
    assert_close(region.hessian(x)[mask], fd(region.grad, x, H_HESS)[mask])


@SETTINGS
@given(x=points())
def test_box_per_axis_derivatives(x: np.ndarray) -> None:
    for box in (Box((0.5, 1.0, 0.2)), Box((0.3, 0.3, 1.5), normalized=False)):
        f = box.values(x)
        assert f.shape == x.shape
        g = box.grads(x)
        h = box.hessians(x)
        assert g.shape == (*x.shape[:-1], 3, 3)
        assert h.shape == (*x.shape[:-1], 3, 3, 3)
        assert_close(g, fd(box.values, x, H_GRAD))
        assert_close(h, fd(box.grads, x, H_HESS))
        cf, cg, ch = box.components(x)
        np.testing.assert_array_equal(cf, f)
        np.testing.assert_array_equal(cg, g)
        np.testing.assert_array_equal(ch, h)


@SETTINGS
@given(x=points())
def test_box_aggregate_is_max_of_axes(x: np.ndarray) -> None:
    box = Box((0.5, 1.0, 0.2))
    f = box.values(x)
    np.testing.assert_array_equal(box.value(x), f.max(axis=-1))
    np.testing.assert_array_equal(box.contains(x), np.all(np.abs(x) <= box.half_widths, axis=-1))
    top2 = np.sort(f, axis=-1)[..., -2:]
    mask = (top2[..., 1] - top2[..., 0]) > 1e-3  # unique maximiser within the stencil
    assume(mask.any())
    assert_close(box.grad(x)[mask], fd(box.value, x, H_GRAD)[mask])
    assert_close(box.hessian(x)[mask], fd(box.grad, x, H_HESS)[mask])


def test_raw_forms_are_the_papers_equations() -> None:
    d = np.array([[0.3, -0.4, 1.2], [2.0, 0.0, -0.5]])
    np.testing.assert_allclose(Sphere(0.8, normalized=False).value(d), (d**2).sum(-1) - 0.64)
    a = np.array([1.6, 1.2, 0.9])
    np.testing.assert_allclose(
        Ellipsoid(a, normalized=False).value(d), ((d / a) ** 2).sum(-1) - 1.0
    )
    # normalized = raw times the documented scale
    np.testing.assert_allclose(Sphere(0.8).value(d), ((d**2).sum(-1) - 0.64) / 1.6)
    np.testing.assert_allclose(Ellipsoid(a).value(d), (((d / a) ** 2).sum(-1) - 1.0) * 0.45)
    np.testing.assert_allclose(
        PlanarCircle(0.5).value(d), (d[:, 0] ** 2 + d[:, 2] ** 2 - 0.25) / 1.0
    )


@pytest.mark.parametrize(
    ("region", "surface_point", "normal"),
    [
        (Sphere(1.3), [0.0, 1.3, 0.0], [0.0, 1.0, 0.0]),
        (Ellipsoid((2.0, 1.5, 0.8)), [0.0, 0.0, 0.8], [0.0, 0.0, 1.0]),
        (Slab((0.0, 0.0, 2.0), 1.0, 3.0), [5.0, -2.0, 3.0], [0.0, 0.0, 1.0]),
        (HalfSpace((1.0, 1.0, 0.0), 0.5), [0.5 / np.sqrt(2), 0.5 / np.sqrt(2), 0.0], None),
        (Cylinder((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), 0.4), [2.0, 0.0, -0.4], [0.0, 0.0, -1.0]),
        (PlanarCircle(0.09), [0.09, 7.0, 0.0], [1.0, 0.0, 0.0]),
    ],
)
def test_normalized_regions_are_distance_like(region, surface_point, normal) -> None:
    p = np.asarray(surface_point)
    n = region.grad(p)
    assert abs(region.value(p)) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(n), 1.0, rtol=1e-12)
    if normal is not None:
        np.testing.assert_allclose(n, normal, atol=1e-12)
    # a small step along the normal changes the value by the step length (metres)
    for eps in (1e-4, -1e-4):
        np.testing.assert_allclose(region.value(p + eps * n), eps, rtol=2e-3)


def test_cylinder_is_distance_to_segment() -> None:
    cyl = Cylinder((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), 0.5, normalized=False)
    d = np.array([[1.0, 0.3, 0.4], [-1.0, 0.0, 0.0], [3.0, 1.0, 0.0]])
    dist2 = np.array([0.25, 1.0, 2.0])
    np.testing.assert_allclose(cyl.value(d), dist2 - 0.25)
    np.testing.assert_allclose(cyl.axial_parameter(d), [0.5, -0.5, 1.5])
    # Hessian: transverse inside the segment, isotropic beyond the caps
    np.testing.assert_allclose(cyl.hessian(d[0]), 2.0 * np.diag([0.0, 1.0, 1.0]))
    np.testing.assert_allclose(cyl.hessian(d[1]), 2.0 * np.eye(3))


def test_complement_flips_inside() -> None:
    ball = Sphere(1.0)
    comp = Complement(ball)
    d = np.array([[0.2, 0.0, 0.0], [2.0, 0.0, 0.0]])
    np.testing.assert_array_equal(comp.value(d), -ball.value(d))
    np.testing.assert_array_equal(comp.contains(d), [False, True])
    assert comp.normalized is True
    assert Complement(Sphere(1.0, normalized=False)).normalized is False


def test_halfspace_and_slab_insides() -> None:
    deeper_than_one = HalfSpace((0.0, 0.0, -1.0), -1.0)  # NED: z down
    band = Slab((0.0, 0.0, 1.0), 1.0, 3.0)
    z = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 2.0], [0.0, 0.0, 4.0]])
    np.testing.assert_array_equal(deeper_than_one.contains(z), [False, True, True])
    np.testing.assert_array_equal(band.contains(z), [False, True, False])
    np.testing.assert_allclose(HalfSpace((0.0, 3.0, 0.0)).normal, (0.0, 1.0, 0.0))


@pytest.mark.parametrize("region", [*REGIONS, Box((0.5, 1.0, 0.2))], ids=lambda r: type(r).__name__)
def test_batched_matches_single_calls(region: Region) -> None:
    x = np.random.default_rng(3).uniform(-2.0, 2.0, size=(5, 4, 3))
    v, g, h = region.value(x), region.grad(x), region.hessian(x)
    assert v.shape == (5, 4) and g.shape == (5, 4, 3) and h.shape == (5, 4, 3, 3)
    for b in range(5):
        for i in range(4):
            np.testing.assert_allclose(region.value(x[b, i]), v[b, i], rtol=1e-14, atol=0)
            np.testing.assert_allclose(region.grad(x[b, i]), g[b, i], rtol=1e-14, atol=0)
            np.testing.assert_allclose(region.hessian(x[b, i]), h[b, i], rtol=1e-14, atol=0)
    f, cg, ch = region.components(x)
    assert f.shape[:2] == (5, 4) and cg.shape[-1] == 3 and ch.shape[-2:] == (3, 3)
    fv, fg = region.value_and_grad(x)
    np.testing.assert_array_equal(fv, v)
    np.testing.assert_array_equal(fg, g)


def test_band_terms_shapes_and_values() -> None:
    x = np.array([[0.0, 1.0, -2.0]])
    h = np.array([1.0, 1.0, 1.0])
    f, df, d2f = band_terms(x, h)
    np.testing.assert_allclose(f, [[-0.5, 0.0, 1.5]])
    np.testing.assert_allclose(df, [[0.0, 1.0, -2.0]])
    np.testing.assert_allclose(d2f, [[1.0, 1.0, 1.0]])


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Sphere(0.0), "Sphere.radius"),
        (lambda: Sphere(-1.0), "Sphere.radius"),
        (lambda: Sphere(float("nan")), "Sphere.radius"),
        (lambda: Sphere("big"), "Sphere.radius"),
        (lambda: Sphere(1.0, normalized="yes"), "Sphere.normalized"),
        (lambda: Ellipsoid((1.0, 2.0)), "Ellipsoid.semi_axes"),
        (lambda: Ellipsoid((1.0, -1.0, 1.0)), "Ellipsoid.semi_axes"),
        (lambda: Ellipsoid((1.0, np.inf, 1.0)), "Ellipsoid.semi_axes"),
        (lambda: Box((1.0, 1.0, 0.0)), "Box.half_widths"),
        (lambda: Box((1.0, 1.0, 1.0, 1.0)), "Box.half_widths"),
        (lambda: Slab((0.0, 0.0, 0.0), 0.0, 1.0), "Slab.normal"),
        (lambda: Slab((0.0, 0.0, 1.0), 1.0, 1.0), "Slab.upper"),
        (lambda: Slab((0.0, 0.0, 1.0), np.nan, 1.0), "Slab.lower"),
        (lambda: HalfSpace((0.0, 0.0, 0.0)), "HalfSpace.normal"),
        (lambda: HalfSpace((0.0, 0.0, 1.0), np.inf), "HalfSpace.offset"),
        (lambda: Cylinder((1.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.2), "Cylinder.end"),
        (lambda: Cylinder((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0), "Cylinder.radius"),
        (lambda: Cylinder((0.0, 0.0), (1.0, 0.0, 0.0), 1.0), "Cylinder.start"),
        (lambda: PlanarCircle(0.0), "PlanarCircle.radius"),
        (lambda: PlanarCircle(1.0, plane_axes=(0, 0)), "PlanarCircle.plane_axes"),
        (lambda: PlanarCircle(1.0, plane_axes=(0, 3)), "PlanarCircle.plane_axes"),
        (lambda: Complement("ball"), "Complement.region"),
    ],
)
def test_invalid_parameters_raise(build, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        build()


@pytest.mark.parametrize("region", [*REGIONS, Box((0.5, 1.0, 0.2))], ids=lambda r: type(r).__name__)
def test_wrong_last_axis_raises(region: Region) -> None:
    for bad in (np.zeros((4, 2)), np.zeros(4), np.float64(1.0)):
        with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
            region.value(bad)
        with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
            region.grad(bad)
        with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
            region.hessian(bad)


def test_regions_are_hashable_frozen_values() -> None:
    a = Ellipsoid(np.array([1.0, 2.0, 3.0]))
    b = Ellipsoid((1.0, 2.0, 3.0))
    assert a == b and hash(a) == hash(b)
    assert isinstance(a.semi_axes, tuple)
    with pytest.raises(AttributeError):
        a.semi_axes = (1.0, 1.0, 1.0)  # type: ignore[misc]
