"""The differential-drive robot read from its URDF, its wheels rolling without side slip.

Run ``python examples/15_diff_drive_urdf_rolling_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """The differential-drive robot of ``robots/diff_drive.urdf`` imported with wheels: "no_slip".

    The importer found the wheels' no-slip constraint (one axle: one constraint, v = 0) and the
    two wheel torques; the orange arrow is the lateral tyre force, the Lagrange multiplier.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("diff_drive_urdf_rolling")


if __name__ == "__main__":
    main()
