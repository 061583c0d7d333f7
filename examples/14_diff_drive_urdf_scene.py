"""The differential-drive robot read from its URDF, as one free planar body.

Run ``python examples/14_diff_drive_urdf_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """The differential-drive robot of ``robots/diff_drive.urdf``, driven by F_x, F_y and M_z.

    The URDF's planar base joint makes its base a floating planar body; the base box, the
    off-centre payload, the two wheels and the caster are merged into one body, so the centre of
    mass C (the yellow sphere) sits off the reference point B by the file's own numbers.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("diff_drive_urdf")


if __name__ == "__main__":
    main()
