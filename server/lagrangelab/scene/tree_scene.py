"""The scene of a robot given as a kinematic tree (``links`` and joints, as a URDF imports).

Chosen by the model's structure, never its name (:func:`lagrangelab.scene.hub.session_kind`).
Each link is a frame node posed every frame by the engine's

.. math:: {}^0T_c(q) = {}^0T_p(q)\\; T(\\mathrm{xyz}, \\mathrm{rpy})\\; T_{\\mathrm{joint}}(q_j)

(:class:`~lagrangelab.scene.link_poses.LinkPoses`, compiled once per model), and the link's
shapes hang from it at their visual origins (:mod:`lagrangelab.scene.link_shapes`: boxes,
cylinders and spheres; a stand-in box for a link without any, or with only a mesh). Each movable
joint shows its axis as an arrow labelled with its coordinate; each body its centre of mass
(a small sphere); each link its frame axes (off by default). Over them the model's skeleton
(:func:`~lagrangelab.scene.geometry.skeleton_of`: its ``scene`` field's, else the one its links
imply, :mod:`lagrangelab.scene.skeleton_inference`: a segment per jointed link from its origin
p_i(q) to its first child's origin or its centre of mass) is drawn as thin segments with a dot
at each joint, its points compiled on the numeric core like the link poses
(:class:`~lagrangelab.scene.link_poses.PointSet`).

The motion is the derivation's own (:class:`~lagrangelab.scene.motion.MechanismMotion`:
q̈ = M(q)⁻¹(τ − h), RK4 in real time). GUI: play / pause / reset, one slider per joint (its
``limit``, else ±π for a revolute joint and ±max(0.5 m, reach) for a prismatic one) that follows
the motion and, when dragged, pauses it and poses the robot (Play starts from that pose, Reset
returns to it), the parameters, and the energy plot of the mechanism scene.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lagrangelab.scene.geometry import Skeleton, skeleton_of, skeleton_rows
from lagrangelab.scene.link_poses import LinkPoses, PointSet, TreeJoint
from lagrangelab.scene.link_shapes import Shape, link_shapes
from lagrangelab.scene.mechanism_scene import MechanismSession
from lagrangelab.scene.motion import MechanismMotion
from lagrangelab.scene.session import arrow, wxyz_of_matrix, wxyz_z_to

__all__ = ["TreeSession", "joint_range", "shown_value"]

#: link colours (the root link is grey)
LINK_COLOURS = [(230, 120, 60), (70, 130, 220), (80, 175, 95), (205, 160, 50), (160, 90, 200), (50, 170, 175)]
ROOT_COLOUR = (140, 145, 155)
SLIDER_STEP = 0.01
SHAPE_OPACITY = 0.8


def joint_range(joint: TreeJoint, reach: float) -> tuple[float, float]:
    """The slider range of a joint: its limit, else (−π, π) for a revolute joint and
    ±max(0.5, reach) metres for a prismatic one."""
    if joint.limit is not None:
        return joint.limit
    if joint.type == "revolute":
        return -math.pi, math.pi
    span = round(max(0.5, reach), 2)
    return -span, span


def shown_value(joint: TreeJoint, value: float, lo: float, hi: float) -> float:
    """What a joint's slider shows for q_j: a revolute angle wrapped to [−π, π) (the same pose),
    then clipped into the slider's range (the motion does not know the limits)."""
    if joint.type == "revolute":
        value = (value + math.pi) % (2 * math.pi) - math.pi
    return float(min(hi, max(lo, value)))


class TreeSession(MechanismSession):
    """A kinematic tree in motion under the derived dynamics, drawn from its links' geometry."""

    def build(self) -> None:
        self.motion = MechanismMotion(self.spec, svc=self.service)
        m = self.motion.model
        self.link_poses = LinkPoses(self.motion.numeric)
        if self.skeleton is None:
            self.skeleton = skeleton_of(m)
        self.skeleton_points = PointSet(self.motion.numeric, skeleton_rows(self.skeleton, m) if self.skeleton else {})
        pv = self.motion.numeric.pvals
        self.tree_joints = self.link_poses.joints(pv)
        self.shapes = self._shapes(pv)
        T, coms = self.link_poses.evaluate(np.zeros(m.n), pv)
        bones = list(self.skeleton_points.evaluate(np.zeros(m.n), pv).values())
        self.reach = max([_reach(T, coms, self.link_poses.link_names, self.shapes)]
                         + [float(np.linalg.norm(p)) for p in bones])
        self.ranges = [joint_range(j, self.reach) for j in self.tree_joints]
        q0 = np.zeros(m.n)
        for j, (lo, hi) in zip(self.tree_joints, self.ranges):
            if not lo <= 0.0 <= hi:
                q0[j.index] = 0.5 * (lo + hi)
        self.motion.reset(q0)
        self._drawn: tuple[bytes, tuple[float, ...]] | None = None
        self._build_scene()
        self._build_gui()

    def _shapes(self, pvals: tuple[float, ...]) -> dict[str, list[Shape]]:
        children, centres = self.link_poses.local_offsets(pvals)
        self.centres = centres
        return link_shapes(self.motion.model.data["links"], children, centres)

    # ---- build ----------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        m, s, reach = self.motion.model, self.scene, self.reach
        num = self.motion.numeric
        g = None
        if m.gravity is not None:
            g = num.state_values(list(m.gravity), np.zeros((1, m.n)), np.zeros((1, len(num.core.form.v))))[0]
        up = -g / np.linalg.norm(g) if g is not None and np.linalg.norm(g) > 0 else np.array([0.0, 0.0, 1.0])
        h1 = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        h1 = h1 - (h1 @ up) * up
        h1 /= np.linalg.norm(h1)
        h2 = np.cross(up, h1)
        aim = 0.35 * reach * up + 0.3 * reach * (h1 + h2)  # the GUI panel covers the right third
        self.setup_view(up, aim + reach * (1.25 * h1 - 1.25 * h2 + 0.75 * up), aim)
        cell = 0.1 if reach < 1.5 else 0.5
        size = cell * math.ceil(3.0 * reach / cell)
        s.add_grid(self.n("/grid"), width=size, height=size, plane="xy", wxyz=tuple(wxyz_z_to(up)),
                   cell_size=cell, section_size=5 * cell)
        if g is not None:
            base = -0.8 * reach * (h1 + h2) + 0.5 * reach * up  # off to the left of the robot on screen
            s.add_arrows(self.n("/gravity"), arrow(base, 0.35 * reach * g / np.linalg.norm(g)), (90, 90, 90),
                         shaft_radius=0.008, head_radius=0.022, head_length=0.05)
            s.add_label(self.n("/gravity/label"), "g", position=tuple(base + 0.04 * h1 - 0.1 * reach * up))
        self.link_nodes = []
        self.frame_axes, self.com_markers, self.joint_marks = [], {}, []
        self.shape_nodes: dict[str, list[Any]] = {}
        for i, name in enumerate(self.link_poses.link_names):
            path = self.n(f"/links/{name}")
            self.link_nodes.append(s.add_frame(path, show_axes=False))
            self.frame_axes.append(s.add_frame(f"{path}/axes", axes_length=0.12 * reach, axes_radius=0.004,
                                               visible=False))
            colour = ROOT_COLOUR if i == 0 else LINK_COLOURS[(i - 1) % len(LINK_COLOURS)]
            self.shape_nodes[name] = [self._add_shape(f"{path}/shape{k}", sh, colour)
                                      for k, sh in enumerate(self.shapes[name])]
            if name in self.centres:
                self.com_markers[name] = s.add_icosphere(f"{path}/com", radius=0.012 + 0.01 * reach, color=(25, 25, 30),
                                                         position=tuple(self.centres[name]), subdivisions=2)
        self._add_skeleton(reach)
        names = self.motion.model.coordinate_names
        length = 0.3 * reach  # long enough to come out of the link's own shapes
        for j in self.tree_joints:
            path = self.n(f"/links/{j.link}/joint")
            a = np.asarray(j.axis, float)
            mark = s.add_arrows(path, arrow(np.zeros(3), length * a), (20, 20, 25),
                                shaft_radius=0.004 + 0.002 * reach, head_radius=0.012 + 0.004 * reach, head_length=0.03)
            label = s.add_label(f"{path}/label", names[j.index], position=tuple(1.1 * length * a), font_screen_scale=0.9)
            self.joint_marks += [mark, label]

    def _add_skeleton(self, reach: float) -> None:
        """The skeleton's segments (thin cylinders) and joints (dots), posed by :meth:`_pose_skeleton`."""
        sk = self.skeleton or Skeleton()
        bone = 0.004 + 0.004 * reach
        self._add_links(sk, bone, "/skeleton", (60, 62, 70))
        self.skeleton_joints = [self.scene.add_icosphere(self.n(f"/skeleton/joints/{j}"), radius=2.5 * bone,
                                                         color=(40, 40, 48), subdivisions=2) for j in sk.joints]

    def _pose_skeleton(self, q: np.ndarray, pvals: tuple[float, ...]) -> None:
        sk = self.skeleton
        if sk is None:
            return
        pts = self.skeleton_points.evaluate(q, pvals)
        self._pose_links(sk, pts)
        for name, node in zip(sk.joints, self.skeleton_joints):
            node.position = tuple(pts[name])

    def _add_shape(self, path: str, sh: Shape, colour: tuple[int, int, int]) -> Any:
        s = self.scene
        # a little translucent, so that the centres of mass inside show
        pose = {"position": tuple(sh.origin[:3, 3]), "wxyz": tuple(wxyz_of_matrix(sh.origin[:3, :3])), "opacity": SHAPE_OPACITY}
        if sh.kind == "box":
            c = tuple(int(0.55 * v + 0.45 * 235) for v in colour) if sh.stand_in else colour
            return s.add_box(path, color=c, dimensions=sh.size, **pose)
        if sh.kind == "cylinder":
            return s.add_cylinder(path, radius=sh.size[0], height=sh.size[1], color=colour, **pose)
        return s.add_icosphere(path, radius=sh.size[0], color=colour, **pose)

    def _build_gui(self) -> None:
        m, gui = self.motion.model, self.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"### {m.title}\n{m.summary}")
        self.add_play_controls()
        self.time_md = gui.add_markdown("t = 0.00 s")
        names = m.coordinate_names
        with gui.add_folder("Joints", expand_by_default=True):
            gui.add_markdown("Drag a joint to pose the robot (the motion pauses); Play starts from that pose.")
            self._shown = np.array([shown_value(j, self.motion.q[j.index], lo, hi)
                                    for j, (lo, hi) in zip(self.tree_joints, self.ranges)])
            self.joint_sliders = [
                gui.add_slider(f"{names[j.index]} ({'rad' if j.type == 'revolute' else 'm'})", min=lo, max=hi,
                               step=SLIDER_STEP, initial_value=v)
                for j, (lo, hi), v in zip(self.tree_joints, self.ranges, self._shown)
            ]
        with gui.add_folder("Show", expand_by_default=False):
            self.show_frames = gui.add_checkbox("Link frames ⁰T_i", initial_value=False)
            self.show_coms = gui.add_checkbox("Centres of mass", initial_value=True)
            self.show_joints = gui.add_checkbox("Joint axes", initial_value=True)
            self.show_skeleton = gui.add_checkbox("Skeleton", initial_value=True)
        self._shown_toggles = (False, True, True, True)
        self._add_parameter_sliders()
        self._add_energy_plot()

    # ---- loop -----------------------------------------------------------------------------------
    def sync_controls(self) -> None:
        if self._sync_parameters():
            self._follow_parameters()
        values = np.array([float(s.value) for s in self.joint_sliders])
        if np.any(np.abs(values - self._shown) > 0.5 * SLIDER_STEP):  # a student dragged a joint
            q = self.motion.q.copy()
            for j, v in zip(self.tree_joints, values):
                q[j.index] = v
            self.playing = False
            self.motion.reset(q, np.zeros(len(q)))
            self.history.clear()
            self._shown = values
        toggles = (bool(self.show_frames.value), bool(self.show_coms.value), bool(self.show_joints.value),
                   bool(self.show_skeleton.value))
        if toggles != self._shown_toggles:
            for h in self.frame_axes:
                h.visible = toggles[0]
            for h in self.com_markers.values():
                h.visible = toggles[1]
            for h in self.joint_marks:
                h.visible = toggles[2]
            for h in [*self.links, *self.skeleton_joints]:
                h.visible = toggles[3]
            self._shown_toggles = toggles

    def _follow_parameters(self) -> None:
        """New parameter values move the centres of mass and resize the stand-in boxes."""
        self.shapes = self._shapes(self.motion.numeric.pvals)
        for name, marker in self.com_markers.items():
            marker.position = tuple(self.centres[name])
        for name, nodes in self.shape_nodes.items():
            for sh, node in zip(self.shapes[name], nodes):
                if sh.stand_in:
                    node.dimensions = sh.size
                    node.position = tuple(sh.origin[:3, 3])
                    node.wxyz = tuple(wxyz_of_matrix(sh.origin[:3, :3]))

    def draw(self, slow: bool) -> None:
        mo = self.motion
        pv = mo.numeric.pvals
        key = (mo.q.tobytes(), pv)
        if key != self._drawn:  # a paused robot sends nothing
            T, _ = self.link_poses.evaluate(mo.q, pv)
            for node, Ti in zip(self.link_nodes, T):
                node.position = tuple(Ti[:3, 3])
                node.wxyz = tuple(wxyz_of_matrix(Ti[:3, :3]))
            self._pose_skeleton(mo.q, pv)
            self._drawn = key
        self._follow_sliders(slow)
        self._update_energy(slow)

    def _follow_sliders(self, slow: bool) -> None:
        """The joint sliders show q: a few times a second in motion, at once when paused. A slider
        the student moved since it was last written is left alone (the next frame's
        :meth:`sync_controls` poses the robot by it)."""
        shown = np.array([shown_value(j, self.motion.q[j.index], lo, hi)
                          for j, (lo, hi) in zip(self.tree_joints, self.ranges)])
        changed = np.abs(shown - self._shown) > 1e-9
        if not changed.any() or (self.playing and not slow):
            return
        for k, (slider, v) in enumerate(zip(self.joint_sliders, shown)):
            if not changed[k]:
                continue
            if abs(float(slider.value) - self._shown[k]) > 0.5 * SLIDER_STEP:
                shown[k] = self._shown[k]  # moved by the student: theirs to apply
                continue
            slider.value = float(v)
        self._shown = shown


def _reach(T: np.ndarray, coms: np.ndarray, names: list[str], shapes: dict[str, list[Shape]]) -> float:
    """The robot's size for the camera and the markers: the farthest link origin, centre of mass
    or shape corner from the root, in metres (at least 0.3)."""
    far = [float(np.linalg.norm(c)) for c in coms]
    for Ti, name in zip(T, names):
        for sh in shapes.get(name, []):
            centre = Ti[:3, :3] @ sh.origin[:3, 3] + Ti[:3, 3]
            far.append(float(np.linalg.norm(centre)) + 0.5 * max(sh.size))
        far.append(float(np.linalg.norm(Ti[:3, 3])))
    return max(far + [0.3])
