"""Three rigid links in a vertical plane (a chaotic triple pendulum when unpowered).

Run ``python examples/05_three_link_arm_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """Three rigid links in a vertical plane (a chaotic triple pendulum when unpowered).

    Change the initial state by a hundredth of a radian and watch the motion diverge after a few
    seconds, while K + V stays constant in both runs.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("three_link_arm")


if __name__ == "__main__":
    main()
