"""The pendulum in Cartesian coordinates: the rod as a holonomic constraint.

Run ``python examples/09_pendulum_xy_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """The bob as a free particle at (x, y), held on the circle x^2 + y^2 = l^2 by a multiplier.

    The scene integrates M q'' = -grad V + A^T lam with A q'' + A' q' = 0 and Baumgarte's terms,
    so moving x(0), y(0) or l off the circle pulls the bob back onto it within a fraction of a
    second. Compare with 02_pendulum_scene.py, where the angle theta builds the constraint in
    and no multiplier appears. Every tab gets its own state and animation thread.
    """
    main_for("pendulum_xy")


if __name__ == "__main__":
    main()
