"""A mass on a spring with a damper: F = m x'' + b x' + k x.

Run ``python examples/01_mass_spring_damper_scene.py`` and open the printed URL (127.0.0.1 only).
"""

from lagrangelab.scene.standalone import main_for


def main() -> None:
    """A mass on a spring with a damper: F = m x'' + b x' + k x.

    The box oscillates along the rail; the energy plot shows K + V decaying through the damper
    (b x'^2/2 is the Rayleigh function). Try b = 0 for a constant total energy.
    Every tab gets its own state, sliders and animation thread; the motion is the project's
    own derivation integrated by RK4, never scripted.
    """
    main_for("mass_spring_damper")


if __name__ == "__main__":
    main()
