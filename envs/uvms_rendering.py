"""Matplotlib rendering of a UVMS environment in the vertical (north-down, x-z) plane.

:class:`UVMSRenderer` draws environment ``env_index`` of a
:class:`~shoal.envs.uvms_world.UVMSWorld`: the vehicle hull (its ellipse in the x-z plane,
turned by the pitch), the arm (joints and links, ``p_v + R(e) o_i``) with its end-effector,
the vehicle's sub-regions around their moving reference point and the end-effector's
sub-regions (circles in the vehicle's x-z plane, drawn at ``p_v + R(e) p_md``), and the
vehicle's trail. Off-screen (Agg) ``rgb_array`` frames; matplotlib is imported lazily (the
``shoal[render]`` extra). :func:`shoal.envs.rendering.save_animation` writes a GIF.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .physics import arm
from .physics.rotations import quat_to_rot

__all__ = ["UVMSRenderer"]


class UVMSRenderer:
    """Draws environment ``env_index`` of a UVMS world; :meth:`record` after every step keeps the trail."""

    def __init__(self, world: Any, env_index: int = 0, size: tuple[int, int] = (480, 480), trail_length: int = 400):
        if not 0 <= env_index < world.n_envs:
            raise ValueError(f"env_index: expected 0 <= env_index < {world.n_envs}, got {env_index}")
        self.world, self.env_index, self.size, self.trail_length = world, env_index, size, trail_length
        self._trail: list[np.ndarray] = []
        self._fig = self._ax = self._canvas = None

    def reset(self) -> None:
        self._trail = []
        self.record()

    def record(self) -> None:
        self._trail.append(np.array(self.world.view.position[self.env_index]))
        del self._trail[: max(0, len(self._trail) - self.trail_length)]

    def _setup(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        w, h = self.size
        self._fig = Figure(figsize=(w / 100, h / 100), dpi=100)
        self._canvas = FigureCanvasAgg(self._fig)
        self._ax = self._fig.add_subplot(1, 1, 1)

    def _draw(self) -> None:
        from matplotlib.patches import Circle, Ellipse

        w, b, ax = self.world, self.env_index, self._ax
        sc, prm = w.scenario, w.plant
        ax.clear()
        view = w.view
        p, e, q = view.position[b], view.quaternion[b], view.q[b]
        rot = quat_to_rot(e)
        ref = w.reference()
        p_vd, p_md = np.asarray(ref.p_v)[b], np.asarray(ref.p_m)[b]
        for _, region in sc.vehicle_region.terms:
            ax.add_patch(Circle((p_vd[0], p_vd[2]), float(region.radius), fill=False, lw=1.2, color="tab:blue"))
        c_ee = p + rot @ p_md
        for _, region in sc.ee_region.terms:
            ax.add_patch(Circle((c_ee[0], c_ee[2]), float(region.radius), fill=False, lw=1.2, color="tab:green"))
        a_hull = 1.0 / 2.0 * _hull_length(prm)
        pitch = np.degrees(np.arctan2(-rot[2, 0], rot[0, 0]))
        ax.add_patch(Ellipse((p[0], p[2]), 2 * a_hull, a_hull, angle=-pitch, color="0.6", alpha=0.7))
        joints = p + (rot @ arm.arm_kinematics(prm, q).joints.T).T
        ax.plot(joints[:, 0], joints[:, 2], "-o", color="tab:orange", lw=3, ms=4)
        ax.plot(joints[-1, 0], joints[-1, 2], "*", color="tab:red", ms=12)
        trail = np.asarray(self._trail) if self._trail else p[None]
        ax.plot(trail[:, 0], trail[:, 2], "-", color="0.3", lw=1.0, alpha=0.6)
        centre = 0.5 * (p + c_ee)
        half = max(1.2, float(np.max(np.abs(joints - centre)[:, [0, 2]])) + 0.4)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[2] + half, centre[2] - half)  # down is positive: invert
        ax.set_aspect("equal")
        ax.set_xlabel("north x (m)")
        ax.set_ylabel("down z (m)")
        ax.set_title(f"{sc.name}  t = {float(w.t[b]):.2f} s")
        ax.grid(True, alpha=0.3)

    def render(self) -> np.ndarray:
        """An ``(H, W, 3)`` uint8 frame."""
        if self._fig is None:
            self._setup()
        self._draw()
        self._canvas.draw()
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self._fig = self._ax = self._canvas = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_fig"] = state["_ax"] = state["_canvas"] = None
        return state


def _hull_length(params: Any) -> float:
    """Hull length (m) of the vehicle, from its volume as a 2:1 prolate spheroid (``4/3 pi a b^2``, ``b = a/2``)."""
    volume = float(params.vehicle.volume)
    a = (volume / (np.pi / 3.0)) ** (1.0 / 3.0)
    return 2.0 * a
