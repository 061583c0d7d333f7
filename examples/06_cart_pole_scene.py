"""A cart on a rail carrying a pole, theta from the upward vertical.

Run ``python examples/06_cart_pole_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """A cart on a rail carrying a pole, theta from the upward vertical.

    The pole falls and the cart recoils: the horizontal momentum of the pair is conserved. The
    virtual-work panel shows that a d-x does no work against gravity.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("cart_pole")


if __name__ == "__main__":
    main()
