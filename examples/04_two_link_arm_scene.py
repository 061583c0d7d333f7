"""Two rigid links with centres of mass at lc1, lc2 and inertias I1, I2.

Run ``python examples/04_two_link_arm_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """Two rigid links with centres of mass at lc1, lc2 and inertias I1, I2.

    Links are cylinders between the joints, each centre of mass a sphere with its frame. The
    energy plot shows K and V exchanging while K + V stays flat (RK4 at 4 ms).
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("two_link_arm")


if __name__ == "__main__":
    main()
