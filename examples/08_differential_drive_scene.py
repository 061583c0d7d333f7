"""The differential-drive robot: two wheel torques and no side slip.

Run ``python examples/08_differential_drive_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """The differential-drive robot: two wheel torques and no side slip.

    The sway velocity v stays zero; the orange arrow is the lateral tyre force, the Lagrange
    multiplier lambda of the constraint -sin(psi) X' + cos(psi) Y' = 0.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("differential_drive")


if __name__ == "__main__":
    main()
