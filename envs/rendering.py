"""Matplotlib rendering of a union-boundary environment and GIF export.

:class:`UnionBoundaryRenderer` draws one environment of a
:class:`~shoal.envs.world.MultiAUVWorld` in the vertical North-Down (XZ) plane: the
boundaries' projections (circles for spheres, ellipses for ellipsoids, at the reference
plus their centre offsets), the slots (crosses), the vehicles (numbered dots) and their
trails. ``"rgb_array"`` renders off-screen with the Agg backend; ``"human"`` shows a
pyplot window refreshed with ``plt.pause``. Matplotlib is imported lazily (it is an
optional dependency, ``shoal[render]``).
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from .fileio import atomic_write
from .tasks.obstacles import outline

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


class UnionBoundaryRenderer:
    """Draws environment ``env_index`` of a world; call :meth:`record` after every step
    (trails) and :meth:`render` for a frame."""

    def __init__(
        self,
        world: Any,
        render_mode: str = "rgb_array",
        env_index: int = 0,
        size: tuple[int, int] = (480, 480),
        fps: int = 20,
        trail_length: int = 400,
    ) -> None:
        if render_mode not in ("human", "rgb_array"):
            raise ValueError(f"render_mode: expected 'human' or 'rgb_array', got {render_mode!r}")
        self.world = world
        self.render_mode = render_mode
        self.env_index = int(env_index)
        self.size = (int(size[0]), int(size[1]))
        self.fps = int(fps)
        self.trail_length = int(trail_length)
        self._trail: list[np.ndarray] = []
        self._fig = None
        self._ax = None
        self._canvas = None

    # ------------------------------------------------------------------ data
    def reset(self) -> None:
        self._trail = []
        self.record()

    def record(self) -> None:
        """Append the current vehicle positions (of ``env_index``) to the trails."""
        pos = np.array(self.world.state.position[self.env_index], dtype=float)
        self._trail.append(pos)
        if len(self._trail) > self.trail_length:
            del self._trail[: len(self._trail) - self.trail_length]

    # ------------------------------------------------------------------ drawing
    def _setup(self) -> None:
        from matplotlib.figure import Figure

        w, h = self.size
        dpi = 100
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.ion()
            self._fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            self._fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
            self._canvas = FigureCanvasAgg(self._fig)
        self._ax = self._fig.add_subplot(1, 1, 1)

    def _draw(self) -> None:
        from matplotlib.patches import Circle, Ellipse

        ax = self._ax
        ax.clear()
        w = self.world
        b = self.env_index
        sc = w.scenario
        ref = np.asarray(w.reference().position, dtype=float).reshape(w.n_envs, 3)[b]
        for spec in sc.boundaries:
            cx = ref[0] + spec.center[0]
            cz = ref[2] + spec.center[2]
            if spec.shape == "sphere":
                patch = Circle((cx, cz), spec.size[0], fill=False, lw=1.5, color="0.35")
            else:
                patch = Ellipse((cx, cz), 2 * spec.size[0], 2 * spec.size[2], fill=False, lw=1.5, color="0.35")
            ax.add_patch(patch)
        t = float(w.time[b])
        for ob in sc.obstacles:  # north-down view: spheres as discs, vertical cylinders as bands
            pts = outline(ob, t, (0, 2), (ref[2] - 50.0, ref[2] + 50.0))
            ax.fill(pts[:, 0], pts[:, 1], color="tab:brown", alpha=0.35, lw=0)
        slots = ref + np.asarray(sc.slots, dtype=float)
        pos = np.asarray(w.state.position[b], dtype=float)
        trail = np.asarray(self._trail) if self._trail else pos[None]
        for i in range(w.n_vehicles):
            color = _COLORS[i % len(_COLORS)]
            ax.plot(trail[:, i, 0], trail[:, i, 2], "-", color=color, lw=1.0, alpha=0.6)
            ax.plot(slots[i, 0], slots[i, 2], "x", color=color, ms=8, mew=2)
            if np.all(np.isfinite(pos[i])):
                ax.plot(pos[i, 0], pos[i, 2], "o", color=color, ms=9)
                ax.annotate(str(i), (pos[i, 0], pos[i, 2]), textcoords="offset points", xytext=(6, 6))
        pts = np.concatenate((trail.reshape(-1, 3), slots, ref[None]), axis=0)
        pts = pts[np.all(np.isfinite(pts), axis=-1)]
        extent = max(float(np.max(np.abs(s.size))) for s in sc.boundaries) + 0.5
        lo = np.minimum(pts.min(axis=0), ref - extent)
        hi = np.maximum(pts.max(axis=0), ref + extent)
        cx, cz = (lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2
        half = max(hi[0] - lo[0], hi[2] - lo[2]) / 2 + 0.2
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cz + half, cz - half)  # down is positive: invert
        ax.set_aspect("equal")
        ax.set_xlabel("north x (m)")
        ax.set_ylabel("down z (m)")
        ax.set_title(f"{sc.name}  t = {float(w.time[b]):.2f} s")
        ax.grid(True, alpha=0.3)

    def render(self) -> np.ndarray | None:
        """An ``(H, W, 3)`` uint8 frame (``"rgb_array"``) or ``None`` after showing it."""
        if self._fig is None:
            self._setup()
        self._draw()
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            self._fig.canvas.draw_idle()
            plt.pause(1.0 / max(self.fps, 1))
            return None
        self._canvas.draw()
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        if self._fig is not None and self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = self._ax = self._canvas = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_fig"] = state["_ax"] = state["_canvas"] = None
        return state


def save_animation(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: int = 20) -> str:
    """Write ``frames`` (``(H, W, 3)`` uint8) as a GIF at ``path`` atomically (a temporary
    file in the same folder, then ``os.replace``); returns the path."""
    import imageio.v2 as imageio

    frames = [np.asarray(f, dtype=np.uint8) for f in frames]
    if not frames:
        raise ValueError("save_animation: no frames")
    buffer = io.BytesIO()
    imageio.mimsave(buffer, frames, format="GIF", duration=1.0 / max(fps, 1), loop=0)
    atomic_write(path, lambda fh: fh.write(buffer.getvalue()))
    return os.fspath(path)


class RenderingMixin:
    """``render`` / ``close`` / pickling for the env front ends over a core.

    The host sets ``self.render_mode``, ``self.core`` (a ``UnionBoundaryCore``),
    ``self.metadata["render_fps"]`` and ``self._renderer = None``; it calls
    :meth:`_render_reset` after reset and :meth:`_render_step` after each step.
    """

    _renderer: UnionBoundaryRenderer | None

    def _render_reset(self) -> None:
        if self.render_mode is not None:
            if self._renderer is None:
                self._renderer = self._make_renderer()
            self._renderer.reset()

    def _render_step(self) -> None:
        if self._renderer is not None:
            self._renderer.record()
        if self.render_mode == "human":
            self.render()

    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = self._make_renderer()
            self._renderer.reset()
        return self._renderer.render()

    def _make_renderer(self) -> UnionBoundaryRenderer:
        return UnionBoundaryRenderer(self.core.world, self.render_mode, fps=self.metadata["render_fps"])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_renderer"] = None  # matplotlib figures do not pickle; rebuilt on demand
        return state
