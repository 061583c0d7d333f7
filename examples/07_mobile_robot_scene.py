"""The mobile robot with its centre of mass C off the reference point B.

Run ``python examples/07_mobile_robot_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """The mobile robot with its centre of mass C off the reference point B.

    Body-frame inputs F_x, F_y, M_z (sliders) are turned into F_X + i F_Y = e^{i psi}(F_x + i F_y)
    for the Lagrange equations in (X, Y, psi). Move x_bc and y_bc and watch the same inputs give
    another path; the table shows each term of F_x, F_y, M_z (m u', -m v r, -m x_bc r^2, ...).
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("mobile_robot")


if __name__ == "__main__":
    main()
