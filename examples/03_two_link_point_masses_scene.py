"""The slides' first mechanism: point masses at the elbow A and the tip B.

Run ``python examples/03_two_link_point_masses_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """The slides' first mechanism: point masses at the elbow A and the tip B.

    Pick d-q1 and d-q2: the magenta arrows are dr_A = J_A dq and dr_B = J_B dq. With d-q1 = 0 the
    elbow does not move at all, whatever d-q2 is.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("two_link_point_masses")


if __name__ == "__main__":
    main()
