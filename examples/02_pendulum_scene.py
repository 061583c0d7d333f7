"""A point mass on a massless rod.

Run ``python examples/02_pendulum_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """A point mass on a massless rod.

    Compare the swing with the small-angle period 2 pi sqrt(l/g); in the virtual-work panel a
    d-theta moves the bob along the tangent, and m g . dr equals -dV/dtheta d-theta.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("pendulum")


if __name__ == "__main__":
    main()
