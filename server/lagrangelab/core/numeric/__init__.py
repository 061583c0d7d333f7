"""The numbers: one first-order form for every model (``form.py``), compiled once per model with
the parameters as run-time values (``compiled.py``: lambdified functions and generated kernels),
the integrators (``integrators.py``) and simulation and inverse dynamics (``simulation.py``)."""
