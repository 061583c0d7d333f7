"""The 3-DOF elbow arm read from a URDF file (robots/elbow_arm.urdf).

Run ``python examples/12_elbow_arm_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """A spatial arm: a base yaw joint, then shoulder and elbow pitch joints.

    Unlike the planar arms, the yaw joint's inertia about the vertical changes with the shoulder
    and elbow angles (M11 depends on q2 and q3), so a folded arm spins faster than a stretched
    one under the same torque. Every tab gets its own state and animation thread; the motion is
    the project's own derivation integrated by RK4, never scripted.
    """
    main_for("elbow_arm")


if __name__ == "__main__":
    main()
