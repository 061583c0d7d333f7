"""The 6-DOF industrial-style arm read from a URDF file (robots/six_axis_arm.urdf).

Run ``python examples/13_six_axis_arm_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """A UR-like six-axis arm falling under gravity with its joints unpowered.

    The URDF is imported with its numbers kept (numeric parameters): the symbolic derivation of
    six spatial joints with every length and inertia a symbol is too heavy. The first start
    derives the equations, which takes about a minute with today's engine; after that every
    tab gets its own state and animation thread on the cached derivation.
    """
    main_for("six_axis_arm")


if __name__ == "__main__":
    main()
