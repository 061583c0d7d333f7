"""The scene of an arm, a pendulum, a cart-pole, … and of any custom model.

Every body is a sphere at its centre of mass r_i(q) with its frame R_i(q); a model with a
``scene`` field also has the skeleton it asks for (links as cylinders between points or bodies,
joints, a cart, a spring) and starts from its ``initial`` state; a model without one gets the
skeleton its bodies imply (:mod:`.skeleton_inference`), and lines between consecutive bodies
only when none is found. The gravity arrow shows g. The GUI has sliders for the
parameters and the initial state, an energy plot (K, V, K + V) and the virtual-work panel: for a
δq chosen with sliders it draws δr_i = J_i(q) δq at each centre of mass and the weights m_i g,
and tabulates δW_i = m_i g·δr_i, whose sum equals −∂V/∂q·δq (gravity only).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import sympy as sp
from viser import uplot

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.scene.geometry import Skeleton, initial_state, kinematics_for, scene_field
from lagrangelab.scene.motion import MechanismMotion
from lagrangelab.scene.session import SceneSession, arrow, slider_range, wxyz_of_matrix, wxyz_z_to

__all__ = ["MechanismSession"]

COLOURS = [(230, 90, 60), (60, 130, 230), (60, 180, 90), (200, 150, 40), (160, 80, 200), (40, 170, 170)]

_WEIGHT_SCALE = 0.04  # metres of arrow per newton


def angle_coordinates(model: Any) -> set[str]:
    """The coordinates that are angles, by the model's structure: those a body turns with
    (its ``rotation_z``) or that occur inside a sine or cosine of a centre of mass."""
    angles: set[Any] = set()
    for b in model.bodies:
        if b.angle is not None:
            angles |= sp.sympify(b.angle).free_symbols
        for e in b.com:
            for f in sp.sympify(e).atoms(sp.sin, sp.cos):
                angles |= f.free_symbols
    return {str(c) for c in model.q if c in angles}


class MechanismSession(SceneSession):
    """A model's bodies in motion under the derived dynamics, with its energy and virtual work."""

    def __init__(self, target: Any, spec: Any, model_id: str, skeleton: Skeleton | None = None, *,
                 svc: ModelService) -> None:
        super().__init__(target, spec, model_id, svc=svc)
        self.skeleton = skeleton
        #: the last parameter values the engine refused (not offered again until they change)
        self._rejected: dict[str, float] | None = None
        self.history: deque[tuple[float, float, float]] = deque(maxlen=300)

    # ---- build ----------------------------------------------------------------------------------
    def build(self) -> None:
        self.motion = MechanismMotion(self.spec, svc=self.service)
        m = self.motion.model
        self.kin = kinematics_for(self.motion.derivation, self.skeleton)
        q0 = initial_state(m)
        if q0 is not None:
            self.motion.reset(q0)
        self._build_scene()
        self._build_gui()

    def _p(self) -> list[float]:
        return self.kin.param_vector(self.motion.params)

    def _build_scene(self) -> None:
        m = self.motion.model
        p = self._p()
        g = self.kin.gravity(p)
        up = -g / np.linalg.norm(g) if g is not None and np.linalg.norm(g) > 0 else np.array([0.0, 1.0, 0.0])
        self.up = up
        # extent of the drawing at the initial state
        pts = [c for c in self.kin.centres(self.motion.q, p)] + list(self.kin.points(self.motion.q, p).values())
        reach = max([float(np.linalg.norm(x)) for x in pts] + [0.5])
        view = scene_field(m)
        centre = np.zeros(3)
        if view is not None and view.view_centre is not None:
            centre = np.array(view.view_centre, float)
        if view is not None and view.view_reach is not None:
            reach = max(reach, view.view_reach)
        self.reach = reach
        planar = all(b.planar or b.rotation is None for b in m.bodies)
        s = self.scene
        if planar:  # the plane of motion faces the camera, seen slightly from above and aside
            aim = centre + np.array([0.45 * reach, 0.0, 0.0])  # the GUI panel covers the right third
            self.setup_view(up, aim + np.array([0.35, 0.3, 1.5]) * reach, aim)
            s.add_grid(self.n("/grid"), width=4 * reach + 2, height=4 * reach + 2, plane="xy", position=(0.0, 0.0, -0.3),
                       cell_size=0.25, section_size=1.0)
        else:
            self.setup_view(up, centre + np.array([2.0, -2.0, 1.6]) * reach, centre)
            s.add_grid(self.n("/grid"), width=4 * reach + 2, height=4 * reach + 2, plane="xy", cell_size=0.25)
        # gravity arrow, off to the side
        if g is not None:
            base = np.array([-1.15 * reach, 0.9 * reach, 0.0])
            self.g_arrow = s.add_arrows(self.n("/gravity"), arrow(base, 0.5 * g / np.linalg.norm(g)), (90, 90, 90),
                                        shaft_radius=0.015, head_radius=0.04, head_length=0.08)
            s.add_label(self.n("/gravity/label"), "g", position=tuple(base + np.array([0.06, -0.2, 0.0])))
        radius = 0.02 + 0.012 * reach
        sk = self.kin.skeleton
        self._add_links(sk, radius, "/links")
        self.joints = [s.add_cylinder(self.n(f"/joints/{j}"), radius=1.8 * radius, height=5 * radius, color=(50, 50, 60))
                       for j in sk.joints]
        if sk.rail is not None:
            s.add_line_segments(self.n("/rail"), np.array([sk.rail], np.float32), (110, 110, 110), thickness=0.02)
        self.spring = None
        if sk.spring is not None:
            self.spring = s.add_line_segments(self.n("/spring"), np.zeros((1, 2, 3), np.float32), (80, 80, 80), thickness=0.02)
            wall = self.kin.points(self.motion.q, p)[sk.spring[0]]
            s.add_box(self.n("/wall"), color=(120, 120, 120), dimensions=(0.05, 0.6, 0.4), position=tuple(wall))
        masses = self.kin.masses(p)
        self.bodies = []
        for i, b in enumerate(m.bodies):
            colour = COLOURS[i % len(COLOURS)]
            if b.name in sk.boxes:
                node = s.add_box(self.n(f"/bodies/{b.name}"), color=colour, dimensions=(0.4, 0.25, 0.25), opacity=0.85)
            else:
                r = 0.04 + 0.04 * float(np.cbrt(max(masses[i], 1e-6)))
                node = s.add_icosphere(self.n(f"/bodies/{b.name}"), radius=r, color=colour)
            s.add_label(self.n(f"/bodies/{b.name}/label"), f"C{i + 1} {b.name}", position=(0.0, 0.1, 0.1))
            frame = s.add_frame(self.n(f"/frames/{b.name}"), axes_length=0.15 + 0.05 * reach, axes_radius=0.008,
                                visible=b.planar or b.rotation is not None)
            self.bodies.append((node, frame))
        self.chain = None
        if not sk.links and self.skeleton is None and len(m.bodies) > 1:
            self.chain = s.add_line_segments(self.n("/chain"), np.zeros((len(m.bodies) - 1, 2, 3), np.float32),
                                             (120, 120, 130), thickness=0.015)
        self.dr_arrows = s.add_arrows(self.n("/virtual/dr"), np.zeros((len(m.bodies), 2, 3), np.float32), (240, 40, 200),
                                      shaft_radius=0.012, head_radius=0.035, head_length=0.07, visible=False)
        self.w_arrows = s.add_arrows(self.n("/virtual/weights"), np.zeros((len(m.bodies), 2, 3), np.float32), (90, 90, 90),
                                     shaft_radius=0.01, head_radius=0.03, head_length=0.06, visible=False)

    def _add_links(self, sk: Skeleton, radius: float, path: str, colour: tuple[int, int, int] = (150, 155, 165)) -> None:
        """One cylinder per segment of the skeleton (posed by :meth:`_pose_links`)."""
        self.links = [self.scene.add_cylinder(self.n(f"{path}/{a}-{b}"), radius=radius, height=1.0, color=colour)
                      for a, b in sk.links]
        self.link_lengths = [1.0] * len(sk.links)

    def _pose_links(self, sk: Skeleton, pts: dict[str, np.ndarray]) -> None:
        """Each segment's cylinder from point a to point b (its height follows |b − a|)."""
        for k, ((a, b), cyl) in enumerate(zip(sk.links, self.links)):
            d = pts[b] - pts[a]
            length = float(np.linalg.norm(d))
            cyl.position = tuple(0.5 * (pts[a] + pts[b]))
            cyl.wxyz = wxyz_z_to(d)
            if abs(length - self.link_lengths[k]) > 1e-6:
                cyl.height = max(length, 1e-3)
                self.link_lengths[k] = length

    def _build_gui(self) -> None:
        m = self.motion.model
        gui = self.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"### {m.title}\n{m.summary}")
        self.add_play_controls()
        self.time_md = gui.add_markdown("t = 0.00 s")
        self._add_parameter_sliders()
        with gui.add_folder("Initial state", expand_by_default=False):
            self.q0_sliders, self.qd0_sliders = [], []
            angles = angle_coordinates(m)
            for k, name in enumerate(m.coordinate_names):
                lo, hi = (-3.14, 3.14) if name in angles else (-2.0, 2.0)
                self.q0_sliders.append(gui.add_slider(f"{name}(0)", min=lo, max=hi, step=0.01,
                                                      initial_value=float(np.clip(self.motion.q0[k], lo, hi))))
            for name in m.coordinate_names:
                self.qd0_sliders.append(gui.add_slider(f"{name}_dot(0)", min=-5.0, max=5.0, step=0.01, initial_value=0.0))
        with gui.add_folder("Virtual work", expand_by_default=True):
            gui.add_markdown("Pick a virtual displacement δq: each centre of mass moves by δr_i = J_i δq (magenta); "
                             "the weights m_i g (grey) do the work m_i g·δr_i.")
            self.dq_sliders = [gui.add_slider(f"δ{name}", min=-0.5, max=0.5, step=0.01, initial_value=0.0)
                               for name in m.coordinate_names]
            self.show_weights = gui.add_checkbox("Show weights m_i g", initial_value=True)
            self.vw_md = gui.add_markdown("")
        self._add_energy_plot()

    def _add_parameter_sliders(self) -> None:
        """A folder of one slider per model parameter (applied by :meth:`_sync_parameters`)."""
        with self.gui.add_folder("Parameters", expand_by_default=False):
            self.param_sliders = {}
            g = self.motion.model.gravity
            of_gravity = {str(x) for x in g.free_symbols} if g is not None else set()
            for name, value in self.motion.params.items():
                lo, hi, step = slider_range(value, gravity=name in of_gravity)
                self.param_sliders[name] = self.gui.add_slider(name, min=lo, max=hi, step=step, initial_value=value)

    def _add_energy_plot(self) -> None:
        """The uPlot of K, V and K + V against t (filled by :meth:`_update_energy`)."""
        self.energy_plot = self.gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(uplot.Series(label="t (s)"), uplot.Series(label="K", stroke="#d9534f", width=2),
                    uplot.Series(label="V", stroke="#337ab7", width=2), uplot.Series(label="K+V", stroke="#222", width=2)),
            scales={"x": uplot.Scale(time=False)}, title="Energy (J)", aspect=1.6,
        )

    # ---- loop -----------------------------------------------------------------------------------
    def _sync_parameters(self) -> bool:
        """Apply moved parameter sliders (an unphysical set is refused with the engine's
        message); True when new values were taken."""
        values = {k: float(s.value) for k, s in self.param_sliders.items()}
        if values == self.motion.params or values == self._rejected:
            return False
        try:
            self.motion.set_params(values)
        except ModelError as exc:
            self._rejected = values
            self.status.content = f"**Parameters not applied:** {exc.message}"
            return False
        self._rejected = None
        self.status.content = ""
        return True

    def _update_energy(self, slow: bool) -> None:
        """Record (t, K, V) of this frame; on slow frames redraw the plot and the time line."""
        mo = self.motion
        K, V = mo.energies()
        self.history.append((mo.t, K, V))
        if slow:
            h = np.array(self.history)
            self.energy_plot.data = (h[:, 0], h[:, 1], h[:, 2], h[:, 1] + h[:, 2])
            self.time_md.content = f"t = {mo.t:.2f} s · K = {K:.3f} J · V = {V:.3f} J · K+V = {K + V:.4f} J"

    def sync_controls(self) -> None:
        self._sync_parameters()
        q0 = np.array([s.value for s in self.q0_sliders], float)
        qd0 = np.array([s.value for s in self.qd0_sliders], float)
        if not (np.allclose(q0, self.motion.q0) and np.allclose(qd0, self.motion.qd0)):
            self.motion.reset(q0, qd0)
            self.history.clear()

    def reset(self) -> None:
        self.motion.reset()
        self.history.clear()
        self.playing = True
        self.status.content = ""

    def advance(self, h: float) -> None:
        self.motion.step(h)

    def draw(self, slow: bool) -> None:
        mo = self.motion
        p = self._p()
        coms = self.kin.centres(mo.q, p)
        rots = self.kin.rotations(mo.q, p)
        for (node, frame), c, R in zip(self.bodies, coms, rots):
            node.position = tuple(c)
            frame.position = tuple(c)
            if R is not None:
                wxyz = wxyz_of_matrix(R)
                frame.wxyz = wxyz
                node.wxyz = wxyz
        pts = self.kin.points(mo.q, p)
        self._pose_links(self.kin.skeleton, pts)
        for name, j in zip(self.kin.skeleton.joints, self.joints):
            j.position = tuple(pts[name])
        spring = self.kin.skeleton.spring
        if self.spring is not None and spring is not None:
            anchor = pts[spring[0]]
            body = coms[self.kin.body_names.index(spring[1])] - np.array([0.2, 0.0, 0.0])
            self.spring.points = _zigzag(anchor, body)
        if self.chain is not None:
            self.chain.points = np.stack([coms[:-1], coms[1:]], axis=1).astype(np.float32)
        self._update_energy(slow)
        self._draw_virtual_work(coms, p, slow)

    def _draw_virtual_work(self, coms: np.ndarray, p: list[float], slow: bool) -> None:
        mo = self.motion
        dq = np.array([s.value for s in self.dq_sliders], float)
        g = self.kin.gravity(p)
        weights_on = bool(self.show_weights.value) and g is not None
        if weights_on and g is not None:
            W = self.kin.masses(p)[:, None] * g[None, :] * _WEIGHT_SCALE
            self.w_arrows.points = np.stack([coms, coms + W], axis=1).astype(np.float32)
        self.w_arrows.visible = weights_on
        active = bool(np.any(dq != 0.0))
        dr, dW = self.kin.virtual_work(mo.q, p, dq)
        if active:
            self.dr_arrows.points = np.stack([coms, coms + dr], axis=1).astype(np.float32)
        self.dr_arrows.visible = active
        if not slow:
            return
        if not active:
            self.vw_md.content = "*Move a δq slider to see the virtual displacements.*"
            return
        rows = ["| body | δr_i (x, y, z) | m_i g·δr_i |", "|---|---|---|"]
        for name, r, w in zip(self.kin.body_names, dr, dW):
            rows.append(f"| {name} | ({r[0]:+.3f}, {r[1]:+.3f}, {r[2]:+.3f}) | {w:+.4f} J |")
        rows.append(f"| **Σ** | | **{dW.sum():+.4f} J** |")
        if mo.model.potential == 0:
            rows.append(f"| −∂V/∂q·δq | | {-(mo.gravity_gradient() @ dq):+.4f} J |")
        self.vw_md.content = "\n".join(rows)


def _zigzag(a: np.ndarray, b: np.ndarray, turns: int = 10, width: float = 0.08) -> np.ndarray:
    """Segments of a zig-zag spring from a to b (in the plane of a, b and +y)."""
    n = 2 * turns + 2
    s = np.linspace(0.0, 1.0, n)
    pts = a[None, :] + s[:, None] * (b - a)[None, :]
    offs = np.zeros(n)
    offs[1:-1] = width * np.where(np.arange(1, n - 1) % 2 == 0, 1.0, -1.0)
    pts[:, 1] += offs
    return np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
