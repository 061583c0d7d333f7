"""The derivation, symbolically: the Euler-Lagrange steps (``steps.py``, run by
``derivation.py``), the equations in generalized speeds (``speeds.py``), the floating planar
body's commentary (``planar_body.py``), and what they use: kinematics, simplification, the
properties of M and C, the regressor, and answer checking (``check.py``)."""
