"""The pan-tilt camera head read from a URDF file (robots/pan_tilt.urdf).

Run ``python examples/11_pan_tilt_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """A pan joint about the vertical and a tilt joint about a horizontal axis.

    The camera hangs on a fixed joint, so the import merges it into the tilt link (masses add,
    the inertia moves by the parallel-axis theorem). Spin the pan joint and watch the tilt link
    pulled outwards by the centrifugal term of C(q, q̇) q̇ while gravity pulls it down. Every tab
    gets its own state and animation thread; the motion is the project's own derivation.
    """
    main_for("pan_tilt")


if __name__ == "__main__":
    main()
