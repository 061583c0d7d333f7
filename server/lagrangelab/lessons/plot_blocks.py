"""The checks of a ``plot`` block: its kind, the parameter sliders, the initial states, the time
span and integrator, a sweep (``evaluate``), and an ``inverse`` plot's trajectory and gains."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.numeric.integrators import INTEGRATORS, ROUND_TRIP
from lagrangelab.lessons.control_plot import check_control, check_quantities
from lagrangelab.lessons.numbers import bad_seconds, is_number
from lagrangelab.lessons.reader_base import BlockReader
from lagrangelab.lessons.spec import PLOT_KINDS, suggest


class PlotBlocks(BlockReader):
    """``plot`` blocks."""

    def _check_plot(self, data: dict[str, Any], line: int, block: dict[str, Any]) -> None:
        model = self._model_of(data, line, "plot")
        kind = data.get("kind", "simulate")
        if kind not in PLOT_KINDS:
            self.error(self.at("kind", line), f"'kind' must be one of {', '.join(PLOT_KINDS)} (got {kind!r}).")
        block["plot_kind"] = kind
        info = builtin_data(model) if model else {}
        block["sliders"] = self._plot_sliders(data, line, model, info)
        self._plot_states(data, line, block, model, info, kind)
        self._plot_timing(data, line, model, info)
        if kind == "evaluate":
            self._plot_sweep(data, line, model, info)
        if kind == "inverse":
            self._check_inverse(data, line, block, model, info)
        check_quantities(data, lambda key, msg: self.error(self.at(key, line), msg))
        if kind == "control":
            check_control(data, block, info, lambda key, msg: self.error(self.at(key, line), msg))
        series = data.get("series")
        if series is not None and (not isinstance(series, list) or not all(isinstance(s, str) for s in series)):
            self.error(self.at("series", line), "'series' must be a list of names, e.g. [q1, q2] or [M_11, g_1].")
        else:
            self._plot_legend(data, line, series)

    def _plot_legend(self, data: dict[str, Any], line: int, series: list[str] | None) -> None:
        """``labels`` (series name: the text its legend shows) and ``dashed`` (series drawn dashed,
        so that one lying on another stays visible), both of names in ``series``."""
        labels, dashed = data.get("labels"), data.get("dashed")
        if labels is not None:
            well_formed = isinstance(labels, dict) and all(isinstance(k, str) and isinstance(v, str) and v.strip()
                                                           for k, v in labels.items())
            self._names_in_series("labels", line, labels if well_formed else None, series,
                                  "'labels' must map series names to the text their legend shows.")
        if dashed is not None:
            well_formed = isinstance(dashed, list) and all(isinstance(n, str) for n in dashed)
            self._names_in_series("dashed", line, dashed if well_formed else None, series,
                                  "'dashed' must be a list of series names.")

    def _names_in_series(self, key: str, line: int, names: Iterable[str] | None, series: list[str] | None,
                         malformed: str) -> None:
        """The error ``malformed`` when ``names`` is None (not of the key's shape), else one naming
        every name not in ``series``."""
        if names is None:
            self.error(self.at(key, line), malformed)
            return
        unknown = set(names) - set(series or [])
        if unknown:
            self.error(self.at(key, line), f"'{key}' names {', '.join(sorted(unknown))}, not in 'series'.")

    def _plot_sliders(self, data: dict[str, Any], line: int, model: str | None,
                      info: dict[str, Any]) -> list[dict[str, Any]]:
        """The parameter sliders (``params``: names, or name: [min, max]), each from the model's
        default (the default range: 0.2 to 3 times it)."""
        defaults = info.get("parameters", {})
        sliders = []
        params = data.get("params", [])
        items: Iterable[tuple[Any, Any]] | None = params.items() if isinstance(params, dict) else ((p, None) for p in params) if isinstance(params, list) else None
        if items is None:
            self.error(self.at("params", line), "'params' must be a list of parameter names (or name: [min, max]).")
            items = []
        for name, rng in items:
            if not isinstance(name, str):
                self.error(self.at("params", line), f"'params' must name parameters of the model, got {name!r}.")
                continue
            if model and name not in defaults:
                self.error(self.at("params", line), f"Unknown parameter '{name}' of {model}{suggest(str(name), defaults)}; "
                                 f"it has {', '.join(defaults)}.")
                continue
            value = float(defaults.get(name, 1.0))
            if rng is None:
                lo, hi = (0.2 * value, 3.0 * value) if value > 0 else (-5.0, 5.0)
            elif (isinstance(rng, list) and len(rng) == 2 and all(isinstance(x, (int, float)) for x in rng)
                  and rng[0] < rng[1]):
                lo, hi = float(rng[0]), float(rng[1])
            else:
                self.error(self.at("params", line), f"The range of '{name}' must be [min, max] with min < max.")
                continue
            sliders.append({"name": name, "min": lo, "max": hi, "value": min(max(value, lo), hi)})
        return sliders

    def _plot_states(self, data: dict[str, Any], line: int, block: dict[str, Any], model: str | None,
                     info: dict[str, Any], kind: Any) -> None:
        """The initial states ``q0``, ``qdot0`` (a phase plot: one per curve) and a phase plot's
        ``coordinate``."""
        n = len(info.get("coordinates", []))

        def state(vec: Any) -> bool:
            return isinstance(vec, list) and (not n or len(vec) == n) and all(
                is_number(x) for x in vec)

        for key in ("q0", "qdot0"):
            vec = data.get(key)
            if vec is None:
                continue
            if kind == "phase":
                # a list of initial states (one curve each), or one state shared by all
                if not (state(vec) or (isinstance(vec, list) and 1 <= len(vec) <= 32 and all(state(v) for v in vec))):
                    self.error(self.at(key, line), f"'{key}' of a phase plot must be a list of initial states "
                                                   f"(each a list of {n or 'N'} numbers; at most 32), or one state.")
            elif not state(vec):
                self.error(self.at(key, line), f"'{key}' must be a list of {n or 'N'} numbers (one per coordinate).")
        if kind == "phase":
            coords = info.get("coordinates", [])
            coordinate = data.get("coordinate", coords[0] if coords else None)
            if model and coordinate not in coords:
                self.error(self.at("coordinate", line), f"'coordinate' must be one of {', '.join(coords)} (got {coordinate!r}).")
            block["coordinate"] = coordinate  # the axes are labelled before the model is fetched
            if not isinstance(data.get("q0"), list) or not data["q0"] or not isinstance(data["q0"][0], list):
                self.error(self.at("q0", line),
                           "A phase plot needs 'q0': a list of initial states, one curve each.")

    def _plot_timing(self, data: dict[str, Any], line: int, model: str | None, info: dict[str, Any]) -> None:
        """``t_final``, ``dt``, ``stabilization`` (for a model with constraints) and ``integrator``."""
        for key in bad_seconds(data):
            self.error(self.at(key, line), f"'{key}' must be a positive number of seconds.")
        stab = data.get("stabilization")
        if stab is not None and (not is_number(stab) or not 0 <= stab <= 1e4):
            self.error(self.at("stabilization", line), "'stabilization' must be a number from 0 to 10000 (Baumgarte's ω in 1/s).")
        elif stab and model and not info.get("constraints"):
            self.error(self.at("stabilization", line), f"'stabilization' applies to models with constraints; {model} has none.")
        if data.get("integrator") is not None and data["integrator"] not in INTEGRATORS:
            self.error(self.at("integrator", line), f"'integrator' must be one of {', '.join(INTEGRATORS)}.")

    def _plot_sweep(self, data: dict[str, Any], line: int, model: str | None, info: dict[str, Any]) -> None:
        """An ``evaluate`` plot's ``sweep`` coordinate, its ``range`` and number of ``points``."""
        sweep = data.get("sweep")
        coords = info.get("coordinates", [])
        if model and sweep not in coords:
            self.error(self.at("sweep", line), f"An 'evaluate' plot needs 'sweep': the coordinate to vary ({', '.join(coords)}).")
        rng = data.get("range", [-3.14159, 3.14159])
        if not (isinstance(rng, list) and len(rng) == 2 and all(isinstance(x, (int, float)) for x in rng)):
            self.error(self.at("range", line), "'range' must be [min, max].")
        points = data.get("points", 41)
        if not isinstance(points, int) or not 2 <= points <= 201:
            self.error(self.at("points", line), "'points' must be a whole number from 2 to 201.")

    def _check_inverse(self, data: dict[str, Any], line: int, block: dict[str, Any], model: str | None,
                       info: dict[str, Any]) -> None:
        """``kind: inverse``: feed-forward torques along ``trajectory`` (expressions of t and the
        parameters, one per coordinate), replayed on a plant whose parameters are the sliders;
        ``feedback: true`` (or ``{kp: [min, max], kd: [min, max]}``) adds PD gain sliders from 0."""
        coords = info.get("coordinates", [])
        traj = data.get("trajectory")
        if not isinstance(traj, list) or (coords and len(traj) != len(coords)):
            self.error(self.at("trajectory", line), f"An 'inverse' plot needs 'trajectory': {len(coords) or 'N'} "
                                                    f"expressions of t, one per coordinate ({', '.join(coords)}).")
        elif model:
            symbols = {"t": sp.Symbol("t", real=True)} | {name: sp.Symbol(name, real=True) for name in info.get("parameters", {})}
            for i, text in enumerate(traj):
                try:
                    parse_expression(text, symbols, f"trajectory[{i}]")
                except ModelError as err:
                    self.error(self.at("trajectory", line), f"trajectory[{i}]: {err.message}")
        if info.get("constraints"):
            self.error(self.at("kind", line), f"An 'inverse' plot needs a model without constraints; {model} has some.")
        if data.get("integrator") not in (None, *ROUND_TRIP):
            self.error(self.at("integrator", line), "The replay of an 'inverse' plot uses 'rk4' or 'dop853'.")
        if data.get("vary", "robot") not in ("robot", "model"):
            self.error(self.at("vary", line), "'vary' must be 'robot' (the sliders change the robot the torques are "
                                              "sent to) or 'model' (they change the model that computes them, and the robot).")
        fb = data.get("feedback")
        if fb is None or fb is False:
            return
        ranges = {"kp": [0.0, 100.0], "kd": [0.0, 20.0]}
        if isinstance(fb, dict) and set(fb) <= set(ranges) and all(
                isinstance(r, list) and len(r) == 2 and all(is_number(x) for x in r)
                and 0 <= r[0] < r[1] for r in fb.values()):
            ranges |= {k: [float(x) for x in r] for k, r in fb.items()}
        elif fb is not True:
            self.error(self.at("feedback", line), "'feedback' must be true or {kp: [min, max], kd: [min, max]} with 0 ≤ min < max.")
            return
        if any(name in info.get("parameters", {}) for name in ranges):
            self.error(self.at("feedback", line), f"{model} has a parameter named kp or kd; the gain sliders would hide it.")
        block["gains"] = [{"name": name, "min": lo, "max": hi, "value": lo} for name, (lo, hi) in ranges.items()]
