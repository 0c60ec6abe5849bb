"""What the compiled UVMS law (:mod:`.uvms_kernels`) needs from a controller and its desired signals.

* :func:`law_spec`: a :class:`~shoal.controllers.uvms.UVMSSubRegionController`'s gains, regions,
  sub-task, law options and the model's kernel data as a :data:`~.uvms_kernels.LawSpec`;
* :func:`pack_reference`: a :class:`~shoal.envs.tasks.uvms_task.UVMSReference` as rows ``(B, 28)``;
* :func:`region_rows`: an :class:`~shoal.envs.tasks.unions.IntersectionPotential` of quadratic
  sub-regions as rows ``[b, w (3), c, s, centre (3)]``, ``f = s (sum_i w_i d_i^2 - c)``.

Units: SI.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.envs.physics.kernel_arrays import kernel_array
from shoal.envs.physics.uvms_dynamics import geometry, layout, unit_terms
from shoal.envs.physics.uvms_params import theta_from_params
from shoal.envs.tasks.round_regions import Ellipsoid, PlanarCircle, Sphere
from shoal.envs.tasks.unions import IntersectionPotential
from shoal.envs.tasks.uvms_task import UVMSReference

from .uvms_kernels import LAW_ADAPTIVE, LAW_ROBUST, REF_SIZE, REF_SLICES, LawSpec

Array = NDArray[np.float64]

__all__ = ["law_spec", "pack_reference", "region_rows"]

#: Region types of the compiled law (quadratic forms).
QUADRATIC_REGIONS = (Sphere, PlanarCircle, Ellipsoid)


def region_rows(owner: str, potential: IntersectionPotential) -> Array:
    """``(T, 9)`` rows of the sub-regions of ``potential``; a ``ValueError`` naming ``owner`` for a
    region the compiled law does not evaluate (anything but :data:`QUADRATIC_REGIONS`)."""
    rows = []
    for (weight, region), centre in zip(potential.terms, potential.centers, strict=True):
        if isinstance(region, QUADRATIC_REGIONS):
            w, c, s = region.quadratic_form()
        else:
            names = ", ".join(t.__name__ for t in QUADRATIC_REGIONS)
            kind = type(region).__name__
            raise ValueError(f"{owner}: the UVMS law evaluates sub-regions of type {names}; got {kind}")
        rows.append([float(weight), *np.asarray(w, dtype=float), float(c), float(s), *np.asarray(centre, dtype=float)])
    return np.ascontiguousarray(rows, dtype=np.float64)


def law_spec(ctrl: Any) -> LawSpec:
    """The :data:`LawSpec` of a :class:`~shoal.controllers.uvms.UVMSSubRegionController` (validated by it)."""
    prm, g, sub = ctrl.params, ctrl.gains, ctrl.subtask
    n, nd, k = prm.n_links, prm.n_dof, ctrl._n_theta
    owner = type(ctrl).__name__
    robust = ctrl.law == "robust"
    lo, hi = (0, ctrl._k_body if ctrl.robust_block == "vehicle" else k) if robust else (0, 0)
    if robust:
        lower = theta_from_params(prm, "paper")[lo:hi] if isinstance(ctrl.phi_lower, str) else ctrl.phi_lower
        phi_lower = kernel_array(lower, (hi - lo,))
    else:
        phi_lower = np.zeros(0)
    tau_max = kernel_array(np.inf if ctrl.tau_max is None else ctrl.tau_max, (nd,))
    return LawSpec(
        n=n,
        lay=layout(prm),
        geom=geometry(prm),
        **_regressor_selection(ctrl, lo, hi),
        kp=np.array(g.kp, dtype=np.float64),
        kr=np.array(g.kr, dtype=np.float64),
        lam=np.array([g.lambda_v1, g.lambda_v2, g.lambda_m1]),
        k_sub=float(g.k_sub),
        gamma=kernel_array(g.gamma_inv, (k,)),
        veh=region_rows(f"{owner}.vehicle_region", ctrl.vehicle_region),
        ee=region_rows(f"{owner}.ee_region", ctrl.ee_region),
        w_man=float(sub.manipulability_weight),
        w_jl=float(sub.joint_limit_weight),
        sqrt_man=bool(sub.sqrt_manipulability),
        q_min=kernel_array(sub.q_min, (n,)),
        q_max=kernel_array(sub.q_max, (n,)),
        c_jl=kernel_array(sub.c, (n,)),
        law=LAW_ROBUST if robust else LAW_ADAPTIVE,
        blockdiag=ctrl.regressor == "blockdiag",
        measured=ctrl.current is not None,
        sigma_r=float(ctrl.sigma_r),
        rho=float(ctrl.rho),
        sign=float(ctrl.robust_sign),
        delta=float(ctrl.robust_delta),
        rob_lo=lo,
        rob_hi=hi,
        phi_lower=phi_lower,
        has_tau_max=ctrl.tau_max is not None,
        tau_max=tau_max,
    )


def _regressor_selection(ctrl: Any, lo: int, hi: int) -> dict[str, Any]:
    """The regressor columns the law forms (adapted, ``Gamma^-1 > 0``, or in the robust block ``[lo, hi)``):
    ``unit_sel (nb, P, ...)`` the unit vectors of each body's selected parameters, ``counts (nb,)``,
    ``col_of (nb K,)`` the column of each parameter in that regressor (-1: not formed), and ``scatter``:
    the non-zeros ``(p, j) -> value`` of the unit vectors per kernel array (to build ``sum_p Phi_p unit_p``)."""
    prm = ctrl.params
    nb, kb = prm.n_bodies, ctrl._k_body
    unit = unit_terms("paper", nb)
    gamma = np.broadcast_to(np.asarray(ctrl.gains.gamma_inv, dtype=float), (nb * kb,))
    chosen = [[p for p in range(kb) if gamma[b * kb + p] > 0 or lo <= b * kb + p < hi] for b in range(nb)]
    width = max(1, max(len(c) for c in chosen))
    unit_sel = tuple(np.zeros((nb, width, *u.shape[2:])) for u in unit)
    col_of = np.full(nb * kb, -1, dtype=np.int64)
    for b, params in enumerate(chosen):
        for i, p in enumerate(params):
            for sel, u in zip(unit_sel, unit, strict=True):
                sel[b, i] = u[b, p]
            col_of[b * kb + p] = b * width + i
    scatter: list[Array] = []
    for u in unit:
        flat = u[0].reshape(kb, -1)
        p_idx, j_idx = np.nonzero(flat)
        scatter += [np.ascontiguousarray(np.stack((p_idx, j_idx), axis=-1), dtype=np.int64), flat[p_idx, j_idx].copy()]
    counts = np.array([len(c) for c in chosen], dtype=np.int64)
    return {"unit_sel": unit_sel, "counts": counts, "col_of": col_of, "scatter": tuple(scatter)}


def pack_reference(ref: UVMSReference, batch: tuple[int, ...]) -> Array:
    """The desired signals as C-contiguous rows ``(prod(batch), 28)`` (layout :data:`REF_SLICES`)."""
    flat = int(np.prod(batch, dtype=int))
    out = np.empty((*batch, REF_SIZE))
    for name, (a, b) in REF_SLICES.items():
        out[..., a:b] = np.asarray(getattr(ref, name), dtype=float)
    return out.reshape(flat, REF_SIZE)
