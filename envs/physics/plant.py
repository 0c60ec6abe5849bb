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
_LAYOUT = {
    False: {"nn": slice(0, 21), "abs": slice(21, 27), "lin": slice(27, 33), "k": slice(33, 36),
            "tau": slice(36, 42)},
    True: {"nn": slice(0, 21), "hh": slice(21, 42), "abs": slice(42, 48), "lin": slice(48, 54),
           "vcd": slice(54, 57), "k": slice(57, 60), "tau": slice(60, 66)},
}  # fmt: skip
_N_FEATURES = {False: 42, True: 66}


def _symmetric_products(v: Array, out: Array) -> None:
    """``out (21, W)`` = ``v_l v_j`` for ``l <= j`` of ``v (6, W)``, row by row."""
    start = 0
    for l in range(6):
        np.multiply(v[l], v[l:], out=out[start : start + 6 - l])
        start += 6 - l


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
    """Preallocated buffers for ``m`` vehicles, padded to whole blocks (component-first).

    Padding columns hold a vehicle at rest at the origin (unit quaternion, no force), so they
    stay finite; they are never returned.
    """

    def __init__(self, m: int, with_current: bool) -> None:
        self.m = m
        self.blocks = -(-m // BLOCK)
        width = self.blocks * BLOCK
        self.features = np.zeros((_N_FEATURES[with_current], width))
        self.qq = np.empty((16, width))
        self.qw = np.empty((12, width))
        self.rot = np.empty((9, width))
        self.prod = np.empty((3, 3, width))
        self.x = np.zeros((13, width))
        self.x[3] = 1.0
        self.stage = self.x.copy()
        self.k = [np.zeros((13, width)) for _ in range(2)]
        self.acc = np.zeros((13, width))
        self.current = (np.zeros((3, width)), np.zeros((3, width))) if with_current else None

    def blocked(self, a: Array) -> Array:
        """View of ``a (rows, width)`` as ``(blocks, rows, BLOCK)`` for stacked products."""
        return a.reshape(a.shape[0], self.blocks, BLOCK).transpose(1, 0, 2)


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
        ws.features[_LAYOUT[ws.current is not None]["tau"], :m] = tau

    def _product(self, ws: _Workspace, a: Array, f: Array, out: Array) -> None:
        """``out = a @ f`` block by block, with one BLAS shape whatever the batch size."""
        np.matmul(a, ws.blocked(f), out=ws.blocked(out))

    # ------------------------------------------------------------------ derivative
    def derivative(
        self,
        ws: _Workspace,
        x: Array,
        out: Array,
        current: tuple[Array, Array] | None = None,
    ) -> Array:
        """Write ``x_dot`` of the padded ``x (13, width)`` into ``out`` (a workspace buffer);
        the force is the one held by :meth:`load`. ``current``: component-first NED
        ``(v_c, v_c_dot)``, ``(3, m)`` each, for a workspace built with current."""
        width = x.shape[1]
        q, nu = x[3:7], x[7:13]
        f = ws.features
        lay = _LAYOUT[ws.current is not None]
        np.multiply(q[:, None], q[None], out=ws.qq.reshape(4, 4, width))
        self._product(ws, self.rot_form, ws.qq, ws.rot)
        ws.rot[0::4] += 1.0  # + I3 (entries 0, 4, 8)
        rot = ws.rot.reshape(3, 3, width)
        np.multiply(rot, nu[None, :3], out=ws.prod)
        np.sum(ws.prod, axis=1, out=out[0:3])
        np.multiply(q[:, None], nu[None, 3:], out=ws.qw.reshape(4, 3, width))
        self._product(ws, self.quat_form, ws.qw, out[3:7])
        _symmetric_products(nu, f[lay["nn"]])
        f[lay["k"]] = ws.rot[6:9]
        nu_h = f[lay["lin"]]
        nu_h[...] = nu
        if ws.current is not None:
            v_c, v_c_dot = ws.current
            v_c[:, : ws.m], v_c_dot[:, : ws.m] = current
            np.multiply(rot, v_c[:, None], out=ws.prod)
            vc_b = ws.prod.sum(axis=0)  # R^T v_c
            np.multiply(rot, v_c_dot[:, None], out=ws.prod)
            vcd = f[lay["vcd"]]
            np.sum(ws.prod, axis=0, out=vcd)
            vcd -= cross_cf(nu[3:], vc_b)  # d/dt (R^T v_c) = R^T v_c_dot - omega x R^T v_c
            nu_h[:3] -= vc_b
            _symmetric_products(nu_h, f[lay["hh"]])
        d = f[lay["abs"]]
        np.abs(nu_h, out=d)
        d *= nu_h
        self._product(ws, self.current if ws.current is not None else self.still, f, out[7:13])
        return out
