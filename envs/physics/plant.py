"""The plant's state derivative as a few linear maps on quadratic features.

The vehicle model of :mod:`.dynamics` is quadratic in the velocities and the rotation of
:mod:`.rotations` is quadratic in the quaternion, so the whole right-hand side of the ODE
is a handful of matrix products over products of state components::

    R(e)     = I3 + A_R (e (x) e)                                  [B 2]
    p_dot    = R(e) nu1                                            [A 1]
    [e_dot]    = G [omega (x) e, nu (x) nu, |nu_h| nu_h, nu_h, vcd_b, k, tau]
    [nu_dot]                                                       [B 4], [A 2], [B 95]

with ``k = R^T e_z`` (the third row of ``R``), ``nu_h = nu - [R^T v_c; 0]`` the velocity
relative to the current and ``vcd_b`` the body-frame current acceleration. ``G`` holds
``1/2 E(e)``, ``-M^-1 C``, ``-M^-1 D``, ``-M^-1 g`` and ``M^-1`` (``M^-1`` computed once).

None of these matrices is derived by hand: :class:`PlantKernel` *probes* the single
implementations (:func:`.dynamics.lhs_cf`, :func:`.rotations.rot_cf`,
:func:`.rotations.quat_derivative_cf`) at unit inputs and reads the coefficients off, so the
model is still written once; ``tests/physics`` checks the kernel against ``lhs_cf`` at
random states, with and without current.

Why: a derivative costs about 15 numpy calls whatever the batch size, instead of about 130
element-wise operations on rows; all buffers live in a per-thread workspace, so a large
batch does not page-fault fresh memory in every stage.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np
from numpy.typing import NDArray

from .dynamics import ModelTerms, lhs_cf
from .rotations import cross_cf, quat_derivative_cf, rot_cf

Array = NDArray[np.float64]

# Features: rows of the feature buffer, one column per vehicle. Products of two velocity
# components appear once each (upper triangle, row by row: nu_l nu_j for l <= j).
_N_SYM = 21
_SYM_L, _SYM_J = np.triu_indices(6)
# The rotation matrix R (9 entries, row by row) is itself a block of features, written there
# by its own product; only its third row ``k = R^T e_z`` has non-zero coefficients.
_LAYOUT = {
    False: {"nn": slice(0, 21), "abs": slice(21, 27), "lin": slice(27, 33), "rot": slice(33, 42),
            "k": slice(39, 42), "tau": slice(42, 48)},
    True: {"nn": slice(0, 21), "hh": slice(21, 42), "abs": slice(42, 48), "lin": slice(48, 54),
           "vcd": slice(54, 57), "rot": slice(57, 66), "k": slice(63, 66), "tau": slice(66, 72)},
}  # fmt: skip
_N_FEATURES = {False: 48, True: 72}


def _symmetric_products(pairs: list[tuple[Array, Array]], out: list[Array]) -> None:
    """``v_l v_j`` for ``l <= j`` into the rows of ``out`` (see :func:`_symmetric_views`);
    ``pairs`` from :func:`_pair_views`."""
    for (v_l, v_tail), rows in zip(pairs, out, strict=True):
        np.multiply(v_l, v_tail, out=rows)


def _fold_symmetric(coef: Array) -> Array:
    """Coefficients on ``v (x) v`` ``(out, 36)`` -> on :func:`_symmetric_products` ``(out, 21)``."""
    c = coef.reshape(-1, 6, 6)
    folded = c + np.swapaxes(c, 1, 2)
    folded[:, np.arange(6), np.arange(6)] *= 0.5
    return folded[:, _SYM_L, _SYM_J]


def _quadratic_form(fn, n: int) -> Array:
    """Coefficients ``A (out, n * n)`` of a homogeneous quadratic ``fn(x) = A (x (x) x)``.

    ``fn`` maps component-first ``(n, P)`` to ``(out, P)``; polarisation splits each cross
    coefficient evenly between ``[a, b]`` and ``[b, a]``.
    """
    eye = np.eye(n)
    diag = fn(eye)  # (out, n): fn(e_a)
    pairs = eye[:, :, None] + eye[:, None, :]  # (n, n, n): e_a + e_b
    both = fn(pairs.reshape(n, n * n)).reshape(-1, n, n)
    cross = 0.5 * (both - diag[:, :, None] - diag[:, None, :])
    idx = np.arange(n)
    cross[:, idx, idx] = diag
    return cross.reshape(-1, n * n)


#: Vehicles are processed in column blocks of this width. Every matrix product is one BLAS
#: call of the same shape per block, so a vehicle's arithmetic does not depend on how many
#: others share the batch: a batch reproduces single runs bit for bit (BLAS picks different
#: kernels, with different rounding, for different matrix widths).
BLOCK = 64


class _Workspace:
    """Preallocated buffers for ``m`` vehicles, padded to whole blocks (component-first), and
    the views the derivative works on (made once: at small batches the Python cost of
    slicing and reshaping is a good part of a step).

    Padding columns hold a vehicle at rest at the origin (unit quaternion, no force), so they
    stay finite; they are never returned.
    """

    def __init__(self, m: int, with_current: bool) -> None:
        self.m = m
        self.blocks = -(-m // BLOCK)
        width = self.blocks * BLOCK
        lay = _LAYOUT[with_current]
        self.with_current = with_current
        self.features = f = np.zeros((_N_FEATURES[with_current], width))
        self.qq = np.empty((16, width))
        self.qw = np.empty((12, width))
        self.rot = f[lay["rot"]]
        self.prod = np.empty((3, 3, width))
        self.x = np.zeros((13, width))
        self.x[3] = 1.0
        self.stage = self.x.copy()
        self.k = [np.zeros((13, width)) for _ in range(2)]
        self.acc = np.zeros((13, width))
        self.current = (np.zeros((3, width)), np.zeros((3, width))) if with_current else None
        # views
        self.qq_outer = self.qq.reshape(4, 4, width)
        self.qw_outer = self.qw.reshape(4, 3, width)
        self.rot_matrix = self.rot.reshape(3, 3, width)
        self.rot_diagonal = self.rot[0::4]
        self.blocked_qq, self.blocked_qw, self.blocked_rot = (self.blocked(a) for a in (self.qq, self.qw, self.rot))
        self.blocked_features = self.blocked(f)
        self.f_lin, self.f_abs, self.f_tau = (f[lay[n]] for n in ("lin", "abs", "tau"))
        self.f_nn = _symmetric_views(f[lay["nn"]])
        if with_current:
            self.f_vcd = f[lay["vcd"]]
            self.f_hh = _symmetric_views(f[lay["hh"]])
            self.h_pairs = _pair_views(self.f_lin)
        self.inputs = {id(a): _InputViews(a) for a in (self.x, self.stage)}
        self.outputs = {id(a): (a[0:3], self.blocked(a[3:7]), self.blocked(a[7:13])) for a in self.k}

    def blocked(self, a: Array) -> Array:
        """View of ``a (rows, width)`` as ``(blocks, rows, BLOCK)`` for stacked products."""
        return a.reshape(a.shape[0], self.blocks, BLOCK).transpose(1, 0, 2)


def _symmetric_views(out: Array) -> list[Array]:
    """The row ranges of :func:`_symmetric_products`' output ``(21, W)``, one per ``l``."""
    starts = np.cumsum([0, 6, 5, 4, 3, 2])
    return [out[s : s + 6 - l] for l, s in enumerate(starts)]


def _pair_views(v: Array) -> list[tuple[Array, Array]]:
    """``(v[l], v[l:])`` for ``l = 0..5`` of ``v (6, W)``."""
    return [(v[l], v[l:]) for l in range(6)]


class _InputViews:
    """Views of one state buffer ``(13, W)``."""

    def __init__(self, x: Array) -> None:
        q, nu = x[3:7], x[7:13]
        self.q_col, self.q_row = q[:, None], q[None]
        self.nu = nu
        self.linear = nu[None, :3]
        self.angular_row = nu[None, 3:]
        self.angular = nu[3:]
        self.pairs = _pair_views(nu)


class PlantKernel:
    """State derivative of :mod:`.integrator`'s ODE for one vehicle model.

    Args:
        terms: the plant's :class:`~.dynamics.ModelTerms` (true parameters).
        mass_matrix_inverse: ``M^-1 (6, 6)`` of the same model.
    """

    _local = threading.local()

    def __init__(self, terms: ModelTerms, mass_matrix_inverse: Array) -> None:
        minv = np.asarray(mass_matrix_inverse, dtype=float)
        self.rot_form = _quadratic_form(lambda e: (rot_cf(e) - np.eye(3)[:, :, None]).reshape(9, -1), 4)
        eye3, eye4, eye6 = np.eye(3), np.eye(4), np.eye(6)
        # 1/2 E(e) omega: bilinear, column a * 3 + i from e = e_a, omega = e_i.
        self.quat_form = quat_derivative_cf(np.repeat(eye4, 3, axis=1), np.tile(eye3, (1, 4)))  # (4, 12)
        def probe(nu=None, v=None, nu_h=None, v_h=None, a_h=None, k=None) -> Array:
            """``lhs_cf`` at a batch of probe inputs (unset ones zero): ``(6, P)``."""
            p = next(x.shape[1] for x in (nu, v, nu_h, v_h, a_h, k) if x is not None)
            z6, z3 = np.zeros((6, p)), np.zeros((3, p))
            return lhs_cf(
                terms,
                z3 if k is None else k,
                z6 if nu is None else nu,
                z6 if v is None else v,
                None,
                z6 if nu_h is None else nu_h,
                z6 if v_h is None else v_h,
                a_h,
            )

        nu_l = np.repeat(eye6, 6, axis=1)  # column l * 6 + j: e_l
        v_j = np.tile(eye6, (1, 6))  # column l * 6 + j: e_j
        # Coriolis C(nu) v is bilinear (odd in nu); |nu_h| damping is even: +-nu isolates it.
        c_rb = 0.5 * (probe(nu=nu_l, v=v_j) - probe(nu=-nu_l, v=v_j))
        c_a = 0.5 * (probe(nu_h=nu_l, v_h=v_j) - probe(nu_h=-nu_l, v_h=v_j))
        d_lin = probe(v_h=eye6)  # D(0) e_j
        d_quad = np.diagonal(  # d_quad_j from |e_j| e_j
            0.5 * (probe(nu_h=eye6, v_h=eye6) + probe(nu_h=-eye6, v_h=eye6)) - d_lin
        )
        restoring = probe(k=eye3)  # (6, 3)
        added_mass = lhs_cf(terms, np.zeros((3, 3)), np.zeros((6, 3)), np.zeros((6, 3)), None,
                            np.zeros((6, 3)), np.zeros((6, 3)), np.vstack((eye3, np.zeros((3, 3)))))  # fmt: skip
        still, cur = _LAYOUT[False], _LAYOUT[True]
        self.still = np.zeros((6, _N_FEATURES[False]))
        self.still[:, still["nn"]] = -minv @ _fold_symmetric(c_rb + c_a)
        self.current = np.zeros((6, _N_FEATURES[True]))
        self.current[:, cur["nn"]] = -minv @ _fold_symmetric(c_rb)
        self.current[:, cur["hh"]] = -minv @ _fold_symmetric(c_a)
        # lhs holds M_A a_h with a_h = -[vcd_b; 0]: nu_dot gains +M^-1 M_A[:, :3] vcd_b.
        self.current[:, cur["vcd"]] = minv @ added_mass
        for g, lay in ((self.still, still), (self.current, cur)):
            g[:, lay["abs"]] = -minv * d_quad
            g[:, lay["lin"]] = -minv @ d_lin
            g[:, lay["k"]] = -minv @ restoring
            g[:, lay["tau"]] = minv
        for a in (self.rot_form, self.quat_form, self.still, self.current):
            a.setflags(write=False)

    # ------------------------------------------------------------------ workspace
    def workspace(self, m: int, with_current: bool) -> _Workspace:
        """This thread's buffers for ``m`` vehicles (a few batch sizes are kept)."""
        cache = getattr(self._local, "cache", None)
        if cache is None:
            cache = self._local.cache = OrderedDict()
        key = (id(self), m, with_current)
        ws = cache.get(key)
        if ws is None:
            ws = cache[key] = _Workspace(m, with_current)
            while len(cache) > 8:
                cache.popitem(last=False)
        else:
            cache.move_to_end(key)
        return ws

    def load(self, ws: _Workspace, x: Array, tau: Array) -> None:
        """Copy ``x (13, m)`` into ``ws.x`` and hold ``tau (6, m)`` (constant over a step)."""
        m = ws.m
        ws.x[:, :m] = x
        ws.f_tau[:, :m] = tau

    # ------------------------------------------------------------------ derivative
    def derivative(
        self,
        ws: _Workspace,
        x: Array,
        out: Array,
        current: tuple[Array, Array] | None = None,
    ) -> Array:
        """Write ``x_dot`` of ``x`` (``ws.x`` or ``ws.stage``, padded ``(13, width)``) into
        ``out`` (one of ``ws.k``); the force is the one held by :meth:`load`. ``current``:
        component-first NED ``(v_c, v_c_dot)``, ``(3, m)`` each, for a workspace built with
        current. Every product is one stacked BLAS call over ``BLOCK``-wide column blocks."""
        xv = ws.inputs[id(x)]
        p_dot, e_dot, nu_dot = ws.outputs[id(out)]
        np.multiply(xv.q_col, xv.q_row, out=ws.qq_outer)
        np.matmul(self.rot_form, ws.blocked_qq, out=ws.blocked_rot)
        ws.rot_diagonal += 1.0  # + I3 (entries 0, 4, 8)
        rot = ws.rot_matrix
        np.multiply(rot, xv.linear, out=ws.prod)
        np.sum(ws.prod, axis=1, out=p_dot)
        np.multiply(xv.q_col, xv.angular_row, out=ws.qw_outer)
        np.matmul(self.quat_form, ws.blocked_qw, out=e_dot)
        _symmetric_products(xv.pairs, ws.f_nn)
        nu_h = ws.f_lin
        nu_h[...] = xv.nu
        if ws.with_current:
            v_c, v_c_dot = ws.current
            v_c[:, : ws.m], v_c_dot[:, : ws.m] = current
            np.multiply(rot, v_c[:, None], out=ws.prod)
            vc_b = ws.prod.sum(axis=0)  # R^T v_c
            np.multiply(rot, v_c_dot[:, None], out=ws.prod)
            vcd = ws.f_vcd
            np.sum(ws.prod, axis=0, out=vcd)
            vcd -= cross_cf(xv.angular, vc_b)  # d/dt (R^T v_c) = R^T v_c_dot - omega x R^T v_c
            nu_h[:3] -= vc_b
            _symmetric_products(ws.h_pairs, ws.f_hh)
        d = ws.f_abs
        np.abs(nu_h, out=d)
        d *= nu_h
        np.matmul(self.current if ws.with_current else self.still, ws.blocked_features, out=nu_dot)
        return out
