"""The mobile robot and the differential-drive robot, seen from above the floor.

The body is a box; its reference point B carries the body frame (x_b, y_b); the centre of mass
C is a sphere labelled "C" at r_BC in the body frame (the planar-body extension's own offset,
:class:`~.planar_geometry.BodyOffset`), joined to B by the offset vector. Arrows show the body-frame velocities u, v of B, the yaw rate r (an arc), the applied
F_x, F_y (at B) and M_z (an arc); trails follow B and C. The GUI shows the current value of
every term of the body-frame equations (see :mod:`.motion`) so a student sees which one
dominates while the robot turns, and a plot of u, v, r.

The differential-drive robot adds its wheels (axle through B, the model's ``scene.wheels``) and the lateral
tyre force λ (the no-side-slip multiplier), drawn at B along y_b.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import viser.transforms as vtf
from viser import uplot

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.scene.motion import DifferentialDriveMotion, MobileRobotMotion
from lagrangelab.scene.planar_geometry import BodyOffset, wheels_of
from lagrangelab.scene.session import SceneSession, arc_segments, arrow, slider_range

__all__ = ["MobileRobotSession", "DifferentialDriveSession"]

_SPEED_SCALE = 0.6  # metres of arrow per m/s
_FORCE_SCALE = 0.08  # metres of arrow per newton
_LAMBDA_SCALE = 0.3  # metres of arrow per newton of lateral tyre force
#: camera: looks at B + aim (right of B: the GUI panel covers the right third), from aim + offset
_CAMERA_AIM = np.array([0.75, -0.05, 0.0])
_CAMERA_OFFSET = np.array([-1.6, -2.1, 1.9])


def _body_size(model_data: dict[str, Any]) -> tuple[float, float, float]:
    for b in model_data.get("bodies", []):
        size = b.get("size")
        if isinstance(size, list) and len(size) == 3 and all(isinstance(x, (int, float)) and 0 < x < 10 for x in size):
            return float(size[0]), float(size[1]), float(size[2])
    return 0.6, 0.4, 0.2


def _fmt_term(label: str) -> str:
    return label.replace("**2", "²").replace("_dot", "̇").replace("*", " ")


class _PlanarRobotSession(SceneSession):
    """Shared drawing of a planar robot body with B, C, the body frame, velocities and trails."""

    motion: MobileRobotMotion | DifferentialDriveMotion | _StaticPose
    param_sliders: dict[str, Any]

    def __init__(self, target: Any, spec: Any, model_id: str, *, svc: ModelService) -> None:
        super().__init__(target, spec, model_id, svc=svc)
        self.trail_b: deque[np.ndarray] = deque(maxlen=400)
        self.trail_c: deque[np.ndarray] = deque(maxlen=400)
        self.nu_history: deque[tuple[float, float, float, float]] = deque(maxlen=300)

    def _build_body(self) -> None:
        self.body_offset = BodyOffset(self.service.derive(self.spec))
        s = self.scene
        L, W, H = _body_size(self.motion.model.data)
        self.size = (L, W, H)
        self.top = H + 0.02
        self.setup_view((0.0, 0.0, 1.0), _CAMERA_AIM + _CAMERA_OFFSET, _CAMERA_AIM)
        self._last_b = np.zeros(3)
        self.follow = None
        s.add_grid(self.n("/floor"), width=20.0, height=20.0, plane="xy", cell_size=0.5, section_size=2.0)
        self.robot = s.add_frame(self.n("/robot"), show_axes=False)
        s.add_box(self.n("/robot/body"), color=(120, 160, 210), dimensions=(L, W, H), position=(0.0, 0.0, H / 2), opacity=0.55)
        s.add_frame(self.n("/robot/B"), show_axes=False, position=(0.0, 0.0, self.top))
        axes = np.array([[[0, 0, 0], [0.45, 0, 0]], [[0, 0, 0], [0, 0.45, 0]]], np.float32)
        axis_colours = np.array([[[220, 30, 30]] * 2, [[30, 170, 30]] * 2], np.uint8)
        s.add_line_segments(self.n("/robot/B/axes"), axes, axis_colours, thickness=0.015)  # x_b, y_b
        s.add_label(self.n("/robot/B/label"), "B", position=(-0.06, -0.06, 0.02))
        s.add_label(self.n("/robot/B/xb"), "x_b", position=(0.5, 0.0, 0.0), font_screen_scale=0.8)
        s.add_label(self.n("/robot/B/yb"), "y_b", position=(0.0, 0.5, 0.0), font_screen_scale=0.8)
        self.c_node = s.add_icosphere(self.n("/robot/C"), radius=0.05, color=(240, 170, 20))
        s.add_label(self.n("/robot/C/label"), "C", position=(0.05, 0.05, 0.06))
        self.offset = s.add_arrows(self.n("/robot/r_BC"), arrow(np.zeros(3), np.array([0.2, 0.1, 0.0])), (240, 170, 20),
                                   shaft_radius=0.008, head_radius=0.025, head_length=0.05)
        self.offset_label = s.add_label(self.n("/robot/r_BC/label"), "", position=(0.0, 0.0, 0.0), font_screen_scale=0.8)
        self.u_arrow = s.add_arrows(self.n("/robot/u"), arrow(np.zeros(3), np.array([0.1, 0, 0])), (220, 40, 40),
                                    shaft_radius=0.018, head_radius=0.045, head_length=0.09)
        self.v_arrow = s.add_arrows(self.n("/robot/v"), arrow(np.zeros(3), np.array([0, 0.1, 0])), (40, 160, 40),
                                    shaft_radius=0.018, head_radius=0.045, head_length=0.09)
        self.u_label = s.add_label(self.n("/robot/u/label"), "u", font_screen_scale=0.8)
        self.v_label = s.add_label(self.n("/robot/v/label"), "v", font_screen_scale=0.8)
        self.r_arc = s.add_line_segments(self.n("/robot/r"), arc_segments(np.zeros(3), 0.3, 0.1, self.top), (40, 80, 220), thickness=0.03)
        self.r_label = s.add_label(self.n("/robot/r/label"), "r", position=(0.3, 0.0, self.top), font_screen_scale=0.8)
        self.trail_b_node = s.add_line_segments(self.n("/trail_B"), np.zeros((1, 2, 3), np.float32), (60, 60, 60), thickness=0.015)
        self.trail_c_node = s.add_line_segments(self.n("/trail_C"), np.zeros((1, 2, 3), np.float32), (240, 170, 20), thickness=0.015)
        self._place_c()

    def _place_c(self) -> None:
        xb, yb = self.body_offset.at(self.motion.params)
        self.c_node.position = (xb, yb, self.top)
        self.offset.points = arrow(np.array([0.0, 0.0, self.top]), np.array([xb, yb, 0.0]))
        self.offset_label.position = (0.5 * xb, 0.5 * yb - 0.06, self.top + 0.03)
        self.offset_label.text = "r_BC"

    def _add_follow(self) -> None:
        self.follow = self.gui.add_checkbox("Camera follows the robot", initial_value=True,
                                            hint="Uncheck to orbit and zoom freely.")

    def _follow_camera(self, b: np.ndarray) -> None:
        """Keep this tab's camera at a fixed offset from B (while "follows" is checked).

        Absolute, not incremental: the camera the client reports back lags behind what was
        sent, so adding displacements to it would leave the robot behind.
        """
        cam = getattr(self.target, "camera", None)
        moved = float(np.linalg.norm(b - self._last_b)) > 1e-6
        self._last_b = b
        if cam is None or self.follow is None or not self.follow.value or not moved:
            return
        look_at = b + _CAMERA_AIM
        cam.position = tuple(look_at + _CAMERA_OFFSET)
        cam.look_at = tuple(look_at)

    def _draw_common(self, slow: bool) -> np.ndarray:
        mo = self.motion
        X, Y, psi = mo.q
        self._follow_camera(np.array([X, Y, 0.0]))
        self.robot.position = (X, Y, 0.0)
        self.robot.wxyz = vtf.SO3.from_z_radians(psi).wxyz
        u, v, r = mo.nu()
        top = np.array([0.0, 0.0, self.top])
        self.u_arrow.points = arrow(top, np.array([_SPEED_SCALE * u, 0.0, 0.0]))
        self.v_arrow.points = arrow(top, np.array([0.0, _SPEED_SCALE * v, 0.0]))
        self.u_label.position = (_SPEED_SCALE * u + 0.05, 0.04, self.top + 0.05)
        self.v_label.position = (0.04, _SPEED_SCALE * v + 0.05, self.top + 0.05)
        self.r_arc.points = arc_segments(np.zeros(3), 0.3, float(np.clip(1.5 * r, -6.0, 6.0)), self.top + 0.01)
        a = float(np.clip(1.5 * r, -6.0, 6.0))
        self.r_label.position = (0.34 * np.cos(a), 0.34 * np.sin(a), self.top + 0.03)
        xb, yb = self.body_offset.at(mo.params)
        c = np.array([X + np.cos(psi) * xb - np.sin(psi) * yb, Y + np.sin(psi) * xb + np.cos(psi) * yb, 0.02])
        if self.frames % 3 == 0:
            self.trail_b.append(np.array([X, Y, 0.02]))
            self.trail_c.append(c)
        self.nu_history.append((mo.t, u, v, r))
        if slow and len(self.trail_b) > 1:
            tb, tc = np.array(self.trail_b), np.array(self.trail_c)
            self.trail_b_node.points = np.stack([tb[:-1], tb[1:]], axis=1).astype(np.float32)
            self.trail_c_node.points = np.stack([tc[:-1], tc[1:]], axis=1).astype(np.float32)
        if slow:
            h = np.array(self.nu_history)
            self.nu_plot.data = (h[:, 0], h[:, 1], h[:, 2], h[:, 3])
        return np.array([u, v, r])

    def _add_nu_plot(self) -> None:
        self.nu_plot = self.gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(uplot.Series(label="t (s)"), uplot.Series(label="u (m/s)", stroke="#d62728", width=2),
                    uplot.Series(label="v (m/s)", stroke="#2ca02c", width=2),
                    uplot.Series(label="r (rad/s)", stroke="#1f4fd0", width=2)),
            scales={"x": uplot.Scale(time=False)}, title="Body-frame velocities of B", aspect=1.6,
        )

    def _param_sliders(self) -> dict[str, Any]:
        """Sliders of the parameters that place C in the body (± 0.4 m), then of its mass and inertia."""
        out = {}
        offsets = self.body_offset.offset_names
        for name in offsets + self.body_offset.inertial_names:
            value = self.motion.params[name]
            if name in offsets:
                lo, hi, step = -0.4, 0.4, 0.01
            else:
                lo, hi, step = slider_range(value)
            out[name] = self.gui.add_slider(name, min=lo, max=hi, step=step, initial_value=value)
        return out

    def _sync_params(self) -> None:
        values = {k: float(s.value) for k, s in self.param_sliders.items()}
        current = {k: self.motion.params[k] for k in values}
        if values != current and values != getattr(self, "_rejected", None):
            try:
                self.motion.set_params(values)
                self._rejected = None
                self._place_c()
            except ModelError as exc:
                self._rejected = values
                self.status.content = f"**Parameters not applied:** {exc.message}"

    def reset(self) -> None:
        self.motion.reset()
        self.trail_b.clear()
        self.trail_c.clear()
        self.nu_history.clear()
        self.playing = True
        self.status.content = ""

    def advance(self, h: float) -> None:
        self.motion.step(h)


class MobileRobotSession(_PlanarRobotSession):
    """The mobile robot under body-frame inputs F_x, F_y, M_z (turned into F_X, F_Y, M_z)."""

    motion: MobileRobotMotion

    def build(self) -> None:
        self.motion = MobileRobotMotion(self.spec, svc=self.service)
        self.motion.body_input[:] = (8.0, 0.0, 1.5)
        self.motion.drag, self.motion.drag_r = 6.0, 2.0
        self._build_body()
        s = self.scene
        top = np.array([0.0, 0.0, self.top])
        self.fx_arrow = s.add_arrows(self.n("/robot/F_x"), arrow(top, np.array([0.1, 0, 0])), (150, 0, 150),
                                     shaft_radius=0.012, head_radius=0.035, head_length=0.07)
        self.fy_arrow = s.add_arrows(self.n("/robot/F_y"), arrow(top, np.array([0, 0.1, 0])), (0, 150, 150),
                                     shaft_radius=0.012, head_radius=0.035, head_length=0.07)
        self.fx_label = s.add_label(self.n("/robot/F_x/label"), "F_x", font_screen_scale=0.8)
        self.fy_label = s.add_label(self.n("/robot/F_y/label"), "F_y", font_screen_scale=0.8)
        self.mz_arc = s.add_line_segments(self.n("/robot/M_z"), arc_segments(np.zeros(3), 0.42, 0.1, self.top), (150, 0, 150), thickness=0.03)
        self.mz_label = s.add_label(self.n("/robot/M_z/label"), "M_z", position=(0.0, 0.45, self.top), font_screen_scale=0.8)
        gui = self.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"### {self.motion.model.title}\nMove the centre of mass C off the axis and watch "
                         "the same inputs give a different motion.")
        self.add_play_controls()
        self._add_follow()
        self.time_md = gui.add_markdown("")
        with gui.add_folder("Centre of mass and inertia"):
            self.param_sliders = self._param_sliders()
        with gui.add_folder("Inputs (body frame, at B)"):
            self.input_sliders = [
                gui.add_slider("F_x (N)", min=-20.0, max=20.0, step=0.1, initial_value=float(self.motion.body_input[0])),
                gui.add_slider("F_y (N)", min=-20.0, max=20.0, step=0.1, initial_value=float(self.motion.body_input[1])),
                gui.add_slider("M_z (N·m)", min=-5.0, max=5.0, step=0.05, initial_value=float(self.motion.body_input[2])),
            ]
            self.drag_slider = gui.add_slider("drag d (N·s/m)", min=0.0, max=20.0, step=0.1, initial_value=self.motion.drag)
            self.drag_r_slider = gui.add_slider("yaw drag d_r (N·m·s)", min=0.0, max=10.0, step=0.1, initial_value=self.motion.drag_r)
            gui.add_markdown("Applied: F_x − d u, F_y − d v, M_z − d_r r; the generalized forces are "
                             "F_X + i F_Y = e^{iψ}(F_x + i F_y).")
        self.terms_md = gui.add_markdown("")
        self._add_nu_plot()

    def sync_controls(self) -> None:
        self._sync_params()
        self.motion.body_input[:] = [float(s.value) for s in self.input_sliders]
        self.motion.drag = float(self.drag_slider.value)
        self.motion.drag_r = float(self.drag_r_slider.value)

    def draw(self, slow: bool) -> None:
        nu = self._draw_common(slow)
        applied = self.motion.applied_body(nu)
        top = np.array([0.0, 0.0, self.top + 0.01])
        self.fx_arrow.points = arrow(top, np.array([_FORCE_SCALE * applied[0], 0.0, 0.0]))
        self.fy_arrow.points = arrow(top, np.array([0.0, _FORCE_SCALE * applied[1], 0.0]))
        self.fx_label.position = (_FORCE_SCALE * applied[0] + 0.05, -0.06, self.top + 0.05)
        self.fy_label.position = (-0.08, _FORCE_SCALE * applied[1] + 0.05, self.top + 0.05)
        mz = float(np.clip(1.2 * applied[2], -6.0, 6.0))
        self.mz_arc.points = arc_segments(np.zeros(3), 0.42, mz, self.top + 0.01)
        self.mz_label.position = (0.46 * np.cos(mz), 0.46 * np.sin(mz), self.top + 0.04)
        if slow:
            self.terms_md.content = self.terms_table(applied)
            u, v, r = nu
            self.time_md.content = f"t = {self.motion.t:.2f} s · u = {u:+.2f} m/s · v = {v:+.2f} m/s · r = {r:+.2f} rad/s"

    def terms_table(self, applied: np.ndarray) -> str:
        """Markdown: each acceleration term of F_x, F_y, M_z now, the largest in bold."""
        terms = self.motion.terms()
        cols = []
        for eq in self.motion.equation_names:
            rows = [t for t in terms if t.equation == eq]
            big = max(rows, key=lambda t: abs(t.value))
            cells = []
            for t in rows:
                text = f"{_fmt_term(t.label)} = {t.value:+.2f}"
                cells.append(f"**{text}**" if t is big and abs(t.value) > 1e-3 else text)
            cols.append(cells)
        height = max(len(c) for c in cols)
        lines = ["#### Terms of the body-frame equations (N, N·m)",
                 "| " + " | ".join(f"{eq} = {applied[k]:+.2f}" for k, eq in enumerate(("F_x", "F_y", "M_z"))) + " |",
                 "|---|---|---|"]
        for i in range(height):
            lines.append("| " + " | ".join(c[i] if i < len(c) else "" for c in cols) + " |")
        return "\n".join(lines)


class DifferentialDriveSession(_PlanarRobotSession):
    """The differential-drive robot: wheel torques, no side slip, lateral force λ."""

    def build(self) -> None:
        self.sim_error: str | None = None
        try:
            self.motion = DifferentialDriveMotion(self.spec, svc=self.service)
        except ModelError as exc:
            self.sim_error = exc.message
            self.motion = _StaticPose(self.spec, self.service)
        if isinstance(self.motion, DifferentialDriveMotion):
            self.motion.command[:] = (0.3, 0.2)
            self.motion.motor_damping = 0.02
        self._build_body()
        s = self.scene
        wheels = wheels_of(self.motion.model)
        b, rho = wheels.at(self.motion.params) if wheels is not None else (0.0, 0.0)
        for side, y in (("right", -b), ("left", b)) if wheels is not None else ():
            s.add_cylinder(self.n(f"/robot/wheel_{side}"), radius=max(rho, 0.03), height=0.04, color=(40, 40, 40),
                           position=(0.0, y, max(rho, 0.03)), wxyz=vtf.SO3.from_x_radians(np.pi / 2).wxyz)
        self.lam_arrow = s.add_arrows(self.n("/robot/lambda"), arrow(np.zeros(3), np.array([0, 0.1, 0])), (200, 60, 0),
                                      shaft_radius=0.015, head_radius=0.04, head_length=0.08)
        self.lam_label = s.add_label(self.n("/robot/lambda/label"), "λ", font_screen_scale=0.8)
        gui = self.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"### {self.motion.model.title}\nThe tyres forbid sideways motion of B; the orange "
                         "arrow is the lateral tyre force λ that enforces it.")
        if self.sim_error is not None:
            gui.add_markdown(f"**Simulation not available:** {self.sim_error} The robot is drawn at rest.")
            self.playing = False
        self.add_play_controls()
        self._add_follow()
        self.time_md = gui.add_markdown("")
        with gui.add_folder("Centre of mass and inertia"):
            self.param_sliders = self._param_sliders()
        with gui.add_folder("Wheel torques"):
            names = [str(x) for x in self.motion.model.inputs][:2]  # the model's own names, right wheel first
            self.tau_sliders = [gui.add_slider(f"{name} (N·m)", min=-1.0, max=1.0, step=0.01, initial_value=value)
                                for name, value in zip(names, (0.3, 0.2))]
            self.damping_slider = gui.add_slider("motor damping c (N·m·s)", min=0.0, max=0.1, step=0.001, initial_value=0.02)
        self._add_nu_plot()

    def sync_controls(self) -> None:
        if not isinstance(self.motion, DifferentialDriveMotion):
            return
        self._sync_params()
        self.motion.command[:] = [float(s.value) for s in self.tau_sliders]
        self.motion.motor_damping = float(self.damping_slider.value)

    def advance(self, h: float) -> None:
        if self.sim_error is None:
            self.motion.step(h)

    def draw(self, slow: bool) -> None:
        self._draw_common(slow)
        lam = float(self.motion.multipliers[0]) if len(self.motion.multipliers) else 0.0
        top = np.array([0.0, 0.0, self.top + 0.01])
        self.lam_arrow.points = arrow(top, np.array([0.0, _LAMBDA_SCALE * lam, 0.0]))
        self.lam_label.position = (0.05, _LAMBDA_SCALE * lam + 0.05, self.top + 0.05)
        if slow:
            u, v, r = self.motion.nu()
            self.time_md.content = (f"t = {self.motion.t:.2f} s · u = {u:+.2f} m/s · v = {v:+.3f} m/s · "
                                    f"r = {r:+.2f} rad/s · λ = {lam:+.3f} N")


class _StaticPose:
    """A robot at rest (when its constrained dynamics cannot be simulated here)."""

    def __init__(self, spec: Any, svc: ModelService) -> None:
        _, self.model = svc.load(spec)
        self.params = {str(k): float(v) for k, v in self.model.parameters.items()}
        self.q = np.zeros(3)
        self.qd = np.zeros(3)
        self.t = 0.0
        self.multipliers = np.zeros(0)

    def nu(self) -> np.ndarray:
        return np.zeros(3)

    def step(self, h: float) -> None:
        """At rest: nothing moves."""

    def reset(self) -> None:
        pass

    def set_params(self, values: dict[str, float]) -> None:
        self.params.update(values)
