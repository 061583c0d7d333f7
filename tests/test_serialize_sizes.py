"""Every expression of the derivation JSON says how large it is, and a big one what it is.

A spatial arm imported from a URDF with its numbers derives to matrices whose entries run to
thousands of characters, with exact fractions of long denominators: the JSON gives each
expression its ``size``, ``big``, ``rounded`` and (when long) a ``summary``, and a big matrix its
``entries``, so that a page can show them collapsed by their summary. Nothing is dropped: the
``sympy`` text stays exact and the entries' LaTeX is each entry's own.
"""

from __future__ import annotations

import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.output.serialize import (
    BIG_LATEX_CHARS,
    ROUNDED_DIGITS,
    SUMMARY_LATEX_CHARS,
    Printers,
    derivation_json,
    expr_json,
)
from lagrangelab.core.symbolic.derivation import Equation, derive_equations
from shared import shared_service
from urdf_random import random_chain

_ARM = None


def _arm() -> tuple[object, dict]:
    """A three-joint chain with arbitrary axes and rpy, its numbers kept: (derivation, JSON)."""
    global _ARM
    if _ARM is None:
        data, _ = import_urdf(random_chain(4, 3, aligned=False), "numeric")
        d = derive_equations(load_model(data))
        _ARM = d, derivation_json(d)
    return _ARM


def _doubles(e: sp.Expr) -> sp.Expr:
    """``e`` with each float read as the IEEE double it denotes (its text has 17 digits)."""
    return e.xreplace({f: sp.Float(float(f)) for f in e.atoms(sp.Float)})


def _expressions(js: dict) -> list[dict]:
    out = [js[k] for k in ("kinetic_energy", "potential_energy", "lagrangian", "mass_matrix", "coriolis_matrix", "gravity_vector")]
    out += js["equations"] + js["christoffel"]["latex"]
    out += [eq for s in js["steps"] for eq in s["equations"]]
    return out


def test_a_small_model_says_it_is_small() -> None:
    js = shared_service().derive_json("two_link_arm")
    assert js["display"] == {"big_latex_chars": BIG_LATEX_CHARS, "summary_latex_chars": SUMMARY_LATEX_CHARS,
                             "rounded_digits": ROUNDED_DIGITS}
    K = js["kinetic_energy"]
    assert K["size"] == {"terms": len(sp.Add.make_args(sp.sympify(K["sympy"]))), "latex_chars": len(K["latex"]),
                         "sympy_chars": len(K["sympy"])}
    assert K["big"] is False and K["rounded"] is False
    M = js["mass_matrix"]
    assert M["shape"] == [2, 2] and M["size"]["rows"] == 2 and M["size"]["nonzero"] == 4
    assert M["big"] is False and "entries" not in M
    for e in _expressions(js):
        assert isinstance(e["big"], bool) and e["rounded"] is False
        assert ("summary" in e) == (e["size"]["latex_chars"] > SUMMARY_LATEX_CHARS) or "shape" in e


def test_a_spatial_arm_has_big_entries_summarised_and_nothing_dropped() -> None:
    d, js = _arm()
    M = js["mass_matrix"]
    assert M["big"] and M["rounded"] and M["shape"] == [3, 3]
    assert len(M["entries"]) == 3 and all(len(row) == 3 for row in M["entries"])
    pr = Printers.for_model(d.model)
    names = dict(d.model.symbols)
    for i in range(3):
        for j in range(3):
            entry = M["entries"][i][j]
            exact = d.mass_matrix[i, j]
            assert entry["latex"] == pr.latex(exact)  # the entry's own LaTeX, rounded for display
            # the exact value, fractions and all; a floating-point derivation's doubles as such
            assert _doubles(sp.sympify(M["sympy"][i][j], locals=names)) == _doubles(exact)
            assert entry["size"]["terms"] == len(sp.Add.make_args(exact))
            assert entry["size"]["sympy_chars"] == len(M["sympy"][i][j])
            assert ("summary" in entry) == (entry["size"]["latex_chars"] > SUMMARY_LATEX_CHARS)
    assert M["size"]["largest_entry_latex_chars"] == max(e["size"]["latex_chars"] for row in M["entries"] for e in row)
    big_cells = [e for row in M["entries"] for e in row if "summary" in e]
    assert big_cells, "an arbitrary-axis arm has long entries in M"
    s = big_cells[0]["summary"]
    assert s["kind"] == "sum" and s["terms"] == big_cells[0]["size"]["terms"]
    assert set(s["symbols"]) <= {"coordinate", "rate", "acceleration", "parameter", "input", "time", "other"}
    assert set(s["symbols"]["coordinate"]) <= {"j1", "j2", "j3"} and "rate" not in s["symbols"]
    assert s["text"].startswith(f"sum of {s['terms']} terms in sin/cos of ")
    # the equations of motion: big scalars with a summary, rates and accelerations named as such
    tau = next(st for st in js["steps"] if st["id"] == "euler_lagrange")["equations"]
    big = [eq for eq in tau if eq["big"]]
    assert big
    for eq in big:
        assert eq["size"]["latex_chars"] > BIG_LATEX_CHARS and eq["summary"]["kind"] == "sum"
        assert {"rate", "acceleration"} <= set(eq["summary"]["symbols"])
        assert eq["summary"]["symbols"]["parameter"] == ["g"]
        assert eq["latex"] == f"{eq['lhs_latex']} = " + pr.latex(sp.sympify(eq["sympy"], locals=names))
    # every big expression can be opened: a scalar has its whole LaTeX, a matrix its entries
    for e in _expressions(js):
        if e["big"]:
            assert "summary" in e or "entries" in e


def test_long_fractions_are_rounded_for_display_only() -> None:
    x = sp.Symbol("x")
    c = sp.Rational(1600000000000000026666666666666667, 10**35)
    js = expr_json(c * sp.sin(x) + sp.Rational(1, 2), Printers({}))
    assert js["rounded"] is True
    assert "0.016" in js["latex"] and "10000000" not in js["latex"]
    assert sp.sympify(js["sympy"]) == c * sp.sin(x) + sp.Rational(1, 2)
    short = expr_json(sp.Rational(31881, 10000) * x, Printers({}))
    assert short["rounded"] is False and r"\frac{31881 x}{10000}" == short["latex"]


def test_summary_sorts_symbols_by_role_in_natural_order() -> None:
    q2, q10, q2d, m, tau = sp.symbols("q2 q10 q2_dot m tau2")
    roles = {"q2": "coordinate", "q10": "coordinate", "q2_dot": "rate", "m": "parameter", "tau2": "input"}
    pr = Printers({}, roles)
    expr = m * q2d**2 * sp.cos(q10) + m * sp.sin(q2) + q10 * m + tau + sp.sqrt(m)
    s = pr.summary(expr)
    assert s["kind"] == "sum" and s["terms"] == 5
    assert s["functions"] == {"cos": ["q10"], "sin": ["q2"]}
    assert s["symbols"] == {"coordinate": ["q2", "q10"], "rate": ["q2_dot"], "parameter": ["m"], "input": ["tau2"]}
    assert s["text"] == "sum of 5 terms in sin/cos of q2, q10; coordinates q2, q10; rates q2_dot; parameters m; inputs tau2"
    many = sp.Add(*sp.symbols("a1:12"))
    assert pr.summary(many)["text"] == "sum of 11 terms; symbols a1, a2, a3, a4, a5 and 6 more"
    prod = pr.summary(m * (q2 + q10 + q2d))
    assert prod["kind"] == "product" and prod["text"].startswith("product of 2 factors, the largest a sum of 3 terms")


def test_an_equation_carries_its_right_hand_sides_size() -> None:
    from lagrangelab.core.output.serialize import equation_json

    x = sp.Symbol("x")
    big = sp.Add(*[sp.Rational(k, 7) * sp.sin(k * x) for k in range(1, 40)])
    eq = equation_json(Equation("f", "f", big), Printers({}))
    assert eq["big"] and eq["size"]["terms"] == 39 and eq["summary"]["text"].startswith("sum of 39 terms in sin of x")
    assert eq["latex"].startswith("f = ")
    mat = equation_json(Equation("A", "A", sp.Matrix([[big, 1], [0, x]])), Printers({}))
    assert mat["big"] and mat["shape"] == [2, 2] and mat["entries"][0][0]["summary"]["terms"] == 39
    assert mat["entries"][1][0] == {"latex": "0", "size": {"terms": 1, "latex_chars": 1, "sympy_chars": 1},
                                    "big": False, "rounded": False}
