"""The ``identify`` lesson block (``lagrangelab.lessons.identify_block``): what the loader serves
and every problem it reports with the line of the offending key."""

from __future__ import annotations

from pathlib import Path

from lagrangelab.lessons.loader import load_lessons
from test_lessons import GOOD, line_of, write_course

BLOCK = """
```identify
model: two_link_arm
title: Identify it
trajectory: ["A*sin(w*t)", "A*cos(2*w*t)"]
sliders:
  A: [0.05, 1.05, 1.0]
  w: [0.1, 2.1]
noise: 0.05
t_final: 20
dt: 0.04
seed: 3
friction:
  viscous: [0.3, 0.15]
rotor_inertia: [0.04, 0.02]
arm: [viscous]
fit: [viscous, rotor]
```
"""


def _read(tmp_path: Path, extra: str):
    folder = write_course(tmp_path / "course", {"01-a.md": GOOD.format(slug="a") + extra}, ["a"])
    return load_lessons(folder), folder / "01-a.md"


def test_a_good_block_is_served_normalised(tmp_path: Path) -> None:
    library, _ = _read(tmp_path, BLOCK)
    assert library.errors == []
    block = next(b for b in library.get("a").blocks if b["kind"] == "identify")
    assert block["sliders"] == [{"name": "A", "min": 0.05, "max": 1.05, "value": 1.0},
                                {"name": "w", "min": 0.1, "max": 2.1, "value": 1.1}]
    assert block["noise"] == {"min": 0.0, "max": 0.2, "value": 0.05}
    assert block["effects"] == [{"name": "viscous", "values": [0.3, 0.15]}, {"name": "rotor", "values": [0.04, 0.02]}]
    assert block["arm"] == ["viscous"] and block["fit"] == ["viscous", "rotor"]
    assert block["coordinates"] == ["q1", "q2"] and block["trajectory"] == ["A*sin(w*t)", "A*cos(2*w*t)"]
    assert block["seed"] == 3 and block["title"] == "Identify it" and "error" not in block


def test_problems_are_reported_with_their_line(tmp_path: Path) -> None:
    bad = """
```identify
model: two_link_arm
trajectory: ["A*sin(t)", "B*cos(t)"]
sliders:
  A: [1, 0]
  m2: [0, 1]
noise: [0.1, 0.5, 0.05]
samples: 5000
seed: -1
friction:
  viscous: [0.3]
arm: [coulomb]
colour: red
```

```identify
model: pendulum_xy
trajectory: ["sin(t)", "cos(t)"]
```
"""
    library, path = _read(tmp_path, bad)
    found = {(e.line, e.message.split(":")[0][:40]) for e in library.errors}
    messages = " | ".join(e.message for e in library.errors)
    lines = {e.line for e in library.errors}
    assert line_of(path, "  A: [1, 0]") - 1 in lines  # the sliders key
    assert "The slider 'A' must be [min, max]" in messages
    assert "The slider name 'm2' must be a short identifier" in messages
    assert line_of(path, 'trajectory: ["A*sin(t)"') in lines and "Unknown symbol 'B'" in messages
    assert line_of(path, "noise: [0.1") in lines and "'noise' must be" in messages
    assert line_of(path, "samples: 5000") in lines and line_of(path, "seed: -1") in lines
    assert line_of(path, "  viscous: [0.3]") - 1 in lines and "2 numbers ≥ 0, one per joint" in messages
    assert line_of(path, "arm: [coulomb]") in lines and "gives no coefficients" in messages
    assert line_of(path, "colour: red") in lines and "Unknown key 'colour' in a 'identify' block" in messages
    assert line_of(path, "model: pendulum_xy") in lines and "without constraints" in messages
    assert found
    blocks = [b for b in library.get("a").blocks if b["kind"] == "identify"]
    assert all("error" in b for b in blocks)


def test_the_block_needs_a_trajectory_per_coordinate(tmp_path: Path) -> None:
    library, path = _read(tmp_path, '\n```identify\nmodel: two_link_arm\ntrajectory: ["sin(t)"]\n```\n')
    assert [(e.line, e.message) for e in library.errors] == [
        (line_of(path, 'trajectory: ["sin(t)"]'), "An 'identify' block needs 'trajectory': 2 expressions of t (and the "
                                                 "slider names), one per coordinate (q1, q2).")]


def test_seconds_must_be_positive_numbers_in_every_block_that_runs(tmp_path: Path) -> None:
    """``t_final`` and ``dt`` are read the same way by a plot and by an identification block:
    ``true`` is not a number of seconds (YAML's booleans are Python ints), nor is ``0``."""
    blocks = """
```plot
kind: simulate
model: two_link_arm
q0: [0.1, 0.2]
qdot0: [0, 0]
t_final: true
dt: 0
```

```identify
model: two_link_arm
trajectory: ["sin(t)", "cos(t)"]
t_final: true
dt: -1
```
"""
    library, path = _read(tmp_path, blocks)
    bad = [(e.line, e.message) for e in library.errors if "positive number of seconds" in e.message]
    assert sorted(line for line, _ in bad) == sorted([line_of(path, "t_final: true"), line_of(path, "dt: 0"),
                                                      line_of(path, "t_final: true", 2), line_of(path, "dt: -1")])
