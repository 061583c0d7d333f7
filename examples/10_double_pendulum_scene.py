"""The double pendulum read from a URDF file (robots/double_pendulum.urdf).

Run ``python examples/10_double_pendulum_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """Two links turning about the same horizontal axis, masses at their ends.

    The model is the URDF imported as a kinematic tree, each mass, inertia and offset a named
    parameter (m_link1, cz_link1, q2_z, ...), so the sliders change the file's numbers. Start it
    from a large angle to see the chaotic motion while K + V stays constant. Every tab gets its
    own state and animation thread; the motion is the project's own derivation, never scripted.
    """
    main_for("double_pendulum")


if __name__ == "__main__":
    main()
