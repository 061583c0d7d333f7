"""The size of a derivation's full answer, estimated from its structure before anything is printed.

The full answer (:func:`.serialize.derivation_text`) shows every expression as its LaTeX and its
sympy text, some more than once (a matrix as a whole and entry by entry, the equations in three
steps); a published 7-joint arm's is about 1 GB of JSON and 80 s of CPU to print. A server that
will not send so much asks first how much it would be: :class:`AnswerSize` writes the answer's
JSON as it would be written (the same :func:`.serialize.derivation_json`, so every key, list and
decision that depends on a length is the answer's own) with printers that print nothing: each
expression's text is a short placeholder carrying an estimate of its length, made in one pass
over the expression's tree (each distinct subtree object once, shared across the whole
derivation), and the estimate is the skeleton's length with each placeholder counted at its
estimated length:

.. math::

    \\text{bytes} \\approx |\\text{skeleton}| + \\sum_{\\text{placeholders } p} (\\hat{\\ell}_p - |p|)

where the estimate :math:`\\hat{\\ell}` of an expression is the sum over its tree of what the
printers write at each node (a symbol's name, an integer's digits, ``" + "`` between a sum's terms,
``\\sin{\\left( … \\right)}`` around a sine's argument; JSON's doubled backslashes counted).
Measured against the printed answers (``bench/answer_size.py``, docs/performance.md "Branch h62").

>>> from lagrangelab.core.model.builtin import builtin_data
>>> from lagrangelab.core.model.model import load_model
>>> from lagrangelab.core.symbolic.derivation import derive_equations
>>> from lagrangelab.core.output.serialize import derivation_text
>>> d = derive_equations(load_model(builtin_data("double_pendulum")))
>>> 0.8 < AnswerSize(d.model).answer_bytes(d) / len(derivation_text(d)) < 1.3
True
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.output.forms import (
    BIG_LATEX_CHARS,
    SUMMARY_LATEX_CHARS,
    Printers,
    matrix_json,
    step_json,
    symbol_roles,
)
from lagrangelab.core.output.serialize import compact_json, derivation_json
from lagrangelab.core.symbolic.records import Derivation, Step
from lagrangelab.core.symbolic.shown import LONG_DENOMINATOR as _LONG_DENOMINATOR
from lagrangelab.core.symbolic.shown import Shown, ShownMatrix

__all__ = ["AnswerLimit", "AnswerSize", "AnswerTooLarge"]

#: a fraction whose denominator exceeds :data:`.shown.LONG_DENOMINATOR` is shown (in LaTeX) as a
#: rounded decimal, about this many characters long
_ROUNDED_CHARS = 10
#: a placeholder in the skeleton, as compact JSON writes it
_PLACEHOLDER = re.compile(rb"\\u0001(\d+)\\u0002")


@dataclass(frozen=True)
class AnswerTooLarge:
    """A full answer not printed because its estimated size is past the server's limit."""

    estimated_bytes: int
    limit_bytes: int


class _Text(str):
    """A placeholder for a printed text: its ``len`` is the estimated length of the text."""

    chars: int

    def __len__(self) -> int:
        return self.chars


@dataclass
class _FakeScan:
    """What :class:`.forms._Scan` finds, made from the symbol sets of the estimate's pass."""

    symbols: set[sp.Basic]
    functions: dict[str, set[sp.Basic]]
    long: set[sp.Rational]
    floats: bool


class AnswerSize:
    """Estimates of the full answer's size (in bytes of compact JSON) for one model's derivation;
    the pass over each subtree is remembered, so estimating the steps as they are derived and
    then the whole answer walks each tree once."""

    def __init__(self, model: Any) -> None:
        self._names: dict[sp.Basic, str] = dict(model.latex_names)
        symbols = list(model.latex_names) + [s for s in _model_symbols(model) if s not in model.latex_names]
        self._symbols: list[sp.Basic] = symbols
        self._bit = {s: 1 << i for i, s in enumerate(symbols)}
        self._width = len(symbols)
        #: id of a subtree -> (the subtree, LaTeX chars, backslashes in them, sympy chars, symbol bits)
        self._memo: dict[int, tuple[Any, int, int, int, int]] = {}
        self._atoms: dict[Any, tuple[Any, int, int, int, int]] = {}
        #: id of a display form not made -> (the form, (LaTeX chars, backslashes, sympy chars, terms))
        self._held: dict[int, tuple[Any, tuple[int, int, int, int]]] = {}
        #: id of a ring -> (the ring, its generators' (LaTeX, backslashes, sympy) chars as arrays)
        self._generators: dict[int, tuple[Any, np.ndarray]] = {}
        #: an exact coefficient -> (shown: 0 or 1, LaTeX, backslashes, sympy chars, a fraction's -1)
        self._coefficients: dict[Any, tuple[int, int, int, int, int]] = {}
        self._printers = _EstimatingPrinters(self, model)
        self._lengths: list[int] = []  # (a placeholder's estimated length in the JSON, by number)

    # ---- what the printers would write ----------------------------------------------------------
    def answer_bytes(self, d: Derivation) -> int:
        """The estimated length of ``derivation_text(d)``."""
        return self._measure(derivation_json(d, self._printers))

    def step_bytes(self, step: Step) -> int:
        """The estimated length of one step's JSON in the full answer."""
        return self._measure(step_json(step, self._printers))

    def _measure(self, out: Any) -> int:
        text = compact_json(out)
        total = len(text)
        for m in _PLACEHOLDER.finditer(text):
            total += self._lengths[int(m.group(1))] - (m.end() - m.start())
        return total

    def _placeholder(self, latex_chars: int, json_chars: int) -> _Text:
        t = _Text(f"\x01{len(self._lengths)}\x02")
        t.chars = latex_chars
        self._lengths.append(json_chars)
        return t

    def latex(self, value: Any) -> _Text:
        """A placeholder for the LaTeX of ``value`` (an expression or a matrix)."""
        if isinstance(value, sp.MatrixBase):
            entries = [self._node(e) for e in value]
            raw = 40 + sum(e[1] + 3 for e in entries) + 4 * value.rows
            backslashes = 6 + sum(e[2] for e in entries) + 2 * value.rows
        else:
            _, raw, backslashes, _, _ = self._node(sp.sympify(value))
        return self._placeholder(raw, raw + backslashes)

    def sympy(self, value: Any) -> _Text:
        """A placeholder for the sympy text of ``value``."""
        if isinstance(value, sp.MatrixBase):
            chars = 8 + sum(self._node(e)[3] + 2 for e in value)
        else:
            chars = self._node(sp.sympify(value))[3]
        return self._placeholder(chars, chars)

    def scan(self, expr: sp.Basic) -> _FakeScan:
        """The symbols and the symbols in sines and cosines of ``expr``, from the pass's bits."""
        bits = self._node(expr)[4]
        w = self._width

        def of(mask: int) -> set[sp.Basic]:
            return {s for i, s in enumerate(self._symbols) if mask >> i & 1}

        full = (1 << w) - 1
        functions = {name: of(bits >> (w * k) & full) for k, name in ((1, "sin"), (2, "cos")) if bits >> (w * k) & full}
        return _FakeScan(of(bits & full), functions, set(), False)

    # ---- a display form not made, from its ring element ----------------------------------------
    def held(self, value: Shown) -> tuple[int, int, int, int] | None:
        """(LaTeX chars, backslashes, sympy chars, terms) of the display form ``value`` not made
        yet, when that form is exactly ``ring.back(x)`` (:meth:`.shown.Shown.plain_element`):
        what :meth:`_node` would find on the tree Σ c · Π g^e, read from x's monomials without
        making it; None: made (it is, or something collects it)."""
        hit = self._held.get(id(value))
        if hit is not None:
            return hit[1]
        got = value.plain_element()
        if got is None:
            return None
        out = self._element(*got)
        self._held[id(value)] = (value, out)
        return out

    def _element(self, ring: Any, x: Any) -> tuple[int, int, int, int]:
        """The estimate of ``ring.back(x)``: each term Mul(c, g₁^e₁, …) (:meth:`_compound`'s
        arithmetic: the factors' chars, k − 1 between k factors, a power's exponent digits and
        3 (``^{}``) or 2 (``**``) characters, a coefficient exactly 1 left out, a lone factor bare,
        a fraction's product 1 char shorter), 3 chars between terms; Σ over the terms."""
        if len(x) == 0:
            return 1, 0, 1, 0
        gens = self._generator_chars(ring)
        mon = np.array(list(x.keys()), dtype=np.int64)
        coeff = np.array(self._coefficient_chars(ring, list(x.values())), dtype=np.int64)
        has_c, c_chars, fraction = coeff[:, 0], coeff[:, 1:4], coeff[:, 4]
        present, power = mon > 0, mon > 1
        digits = np.where(mon >= 100, 3, np.where(mon >= 10, 2, 1)) * power
        factors = present @ gens  # (terms × 3: LaTeX, backslashes, sympy chars)
        factors[:, 0] += (digits + 3 * power).sum(axis=1)
        factors[:, 2] += (digits + 2 * power).sum(axis=1)
        k = present.sum(axis=1) + has_c
        chars = factors + has_c[:, None] * c_chars
        between = np.maximum(k - 1, 0)
        chars[:, 0] += between - fraction * (k >= 2)
        chars[:, 2] += between
        chars[k == 0] = (1, 0, 1)  # (the term 1)
        latex, backslashes, text = (int(v) for v in chars.sum(axis=0))
        t = len(mon)
        return latex + 3 * (t - 1), backslashes, text + 3 * (t - 1), t

    def _generator_chars(self, ring: Any) -> np.ndarray:
        hit = self._generators.get(id(ring))
        if hit is None:
            rows = [self._node(g)[1:4] for g in ring.meanings]
            hit = self._generators[id(ring)] = (ring, np.array(rows, dtype=np.int64).reshape(len(rows), 3))
        return hit[1]

    def _coefficient_chars(self, ring: Any, values: list[Any]) -> list[tuple[int, int, int, int, int]]:
        """Per coefficient: (shown, LaTeX, backslashes, sympy chars, 1 for a short fraction): an
        exact 1 is not shown (:meth:`.TrigRing.back`), a float always is (1.0 too)."""
        if ring.floating:
            to_sympy = ring.R.domain.to_sympy
            return [(1, *self._atom(to_sympy(v))[1:4], 0) for v in values]
        memo = self._coefficients
        out = []
        for v in values:
            hit = memo.get(v)
            if hit is None:
                hit = memo[v] = _exact_chars(int(v.numerator), int(v.denominator))
            out.append(hit)
        return out

    # ---- the pass over a tree -------------------------------------------------------------------
    def _node(self, expr: sp.Basic) -> tuple[Any, int, int, int, int]:
        """(expr, LaTeX chars, backslashes, sympy chars, symbol bits) of ``expr``: each distinct
        subtree object estimated once, its arguments first. Recursive, as the printers are (one
        frame a level where they take several: a tree printing can take, this can)."""
        memo = self._memo
        hit = memo.get(id(expr))
        if hit is not None:
            return hit
        args = expr.args
        if not args:
            out = self._atom(expr)
        else:
            latex = backslashes = text = bits = sums = 0
            for a in args:
                h = memo.get(id(a))
                if h is None:
                    h = self._node(a)
                latex += h[1]
                backslashes += h[2]
                text += h[3]
                bits |= h[4]
                if a.is_Add:
                    sums += 1
            out = self._compound(expr, latex, backslashes, text, bits, sums)
        memo[id(expr)] = out
        return out

    def _atom(self, e: sp.Basic) -> tuple[Any, int, int, int, int]:
        # equal atoms print alike: a number keyed by its value's parts (sympy hashes a Float in
        # Python, slowly), anything else by itself
        key: Any = ("f", e._mpf_, e._prec) if e.is_Float else (e.p, e.q) if e.is_Rational else e
        hit = self._atoms.get(key)
        if hit is None:
            hit = self._atoms[key] = self._atom_estimate(e)
        return hit

    def _atom_estimate(self, e: sp.Basic) -> tuple[Any, int, int, int, int]:
        if e.is_Symbol:
            name = self._names.get(e)
            latex = name if name is not None else e.name
            return e, len(latex), latex.count("\\"), len(e.name), self._bit.get(e, 0)
        if e.is_Integer:
            n = len(str(e.p))
            return e, n, 0, n, 0
        if e.is_Rational:
            p, q = len(str(e.p)), len(str(e.q))
            if e.q > _LONG_DENOMINATOR:  # shown rounded
                return e, _ROUNDED_CHARS, 0, p + q + 1, 0
            return e, p + q + 9, 1, p + q + 1, 0
        if e.is_Float:
            return e, _ROUNDED_CHARS, 0, len(str(e)), 0
        text = str(e)
        return e, len(text) + 2, 1, len(text), 0

    def _compound(self, e: sp.Basic, latex: int, backslashes: int, text: int, bits: int,
                  sums: int) -> tuple[Any, int, int, int, int]:
        """The estimate of ``e`` from the sums over its arguments (``sums`` of them are sums)."""
        k = len(e.args)
        if e.is_Add:
            latex, text = latex + 3 * (k - 1), text + 3 * (k - 1)
        elif e.is_Mul:
            # (a sum in a product is in parentheses)
            latex, backslashes, text = latex + (k - 1) + 13 * sums, backslashes + 2 * sums, text + (k - 1) + 2 * sums
            c = e.args[0]  # (a product's number comes first)
            if c.is_Rational and not c.is_Integer and c.q <= _LONG_DENOMINATOR:
                latex -= 1  # (\frac{p rest}{q}: the fraction's braces hold the product)
        elif e.is_Pow:
            base, exp = e.args
            if exp == -1:
                latex, backslashes, text = latex + 7, backslashes + 1, text + 1
            elif exp == sp.S.Half:
                latex, backslashes, text = latex + 3, backslashes + 1, text + 4
            else:
                latex, text = latex + 3, text + 2
            if base.is_Add or base.is_Mul:
                latex, backslashes, text = latex + 13, backslashes + 2, text + 2
        elif isinstance(e, sp.Function):
            name = type(e).__name__
            latex, backslashes = latex + len(name) + 17 + 2 * (k - 1), backslashes + 3
            text += len(name) + 2 + 2 * (k - 1)
            w = self._width
            if name == "sin":
                bits |= (bits & ((1 << w) - 1)) << w
            elif name == "cos":
                bits |= (bits & ((1 << w) - 1)) << (2 * w)
        else:  # (a relation, a derivative, ...: its arguments and a little)
            latex, backslashes, text = latex + 12 + 2 * k, backslashes + 1, text + len(type(e).__name__) + 2 + 2 * k
        return e, latex, backslashes, text, bits


def _model_symbols(model: Any) -> list[sp.Basic]:
    """The model's symbols named in :func:`.forms.symbol_roles` (coordinates, rates, inputs, ...)."""
    out: list[sp.Basic] = [*model.parameters, *model.inputs, *model.q, *model.qd, *model.qdd, model.t]
    speeds = getattr(model, "speeds", None)
    if speeds is not None:
        out += [*speeds.inputs, *speeds.nu, *speeds.nu_dot]
    return list(dict.fromkeys(out))


def _exact_chars(p: int, q: int) -> tuple[int, int, int, int, int]:
    """:meth:`AnswerSize._atom_estimate` of the coefficient p/q in a product: (shown, LaTeX,
    backslashes, sympy chars, 1 for a fraction written as the product's ``\\frac``)."""
    if p == 1 and q == 1:
        return 0, 0, 0, 0, 0
    n = len(str(p))
    if q == 1:
        return 1, n, 0, n, 0
    d = len(str(q))
    if q > _LONG_DENOMINATOR:
        return 1, _ROUNDED_CHARS, 0, n + d + 1, 0
    return 1, n + d + 9, 1, n + d + 1, 1


class _EstimatingPrinters(Printers):
    """Printers that print nothing: each text is a placeholder carrying its estimated length
    (:class:`AnswerSize`), nothing is shown rounded, a summary is made from the pass's symbols."""

    def __init__(self, size: AnswerSize, model: Any) -> None:
        super().__init__(model.latex_names, symbol_roles(model))
        self._size = size
        self._by_id: dict[int, tuple[Any, dict[str, Any]]] = {}

    def latex(self, value: Any) -> str:
        return self._size.latex(value)

    def sympy(self, value: Any) -> str:
        return self._size.sympy(value)

    def shown(self, value: Any) -> tuple[Any, bool]:
        return value, False

    def scan(self, expr: sp.Basic) -> Any:
        return self._size.scan(expr)

    def held_json(self, value: Any, vector: bool | None) -> dict[str, Any] | None:
        """What :func:`.forms.expr_json` writes of a display form not made, its texts as
        placeholders of the lengths read from its element (:meth:`AnswerSize.held`), the form
        not made; None where an entry is not so read (it is made, as before)."""
        if isinstance(value, Shown):
            entry = self._entry(value)
            return None if entry is None else {"latex": entry[0], "sympy": entry[1]} | entry[2]
        if not isinstance(value, ShownMatrix):
            return None
        entries = [self._entry(e) for e in value.entries]
        if any(e is None for e in entries):
            return None
        return self._matrix_json(value, vector, entries)  # type: ignore[arg-type]

    def _entry(self, e: Any) -> tuple[str, str, dict[str, Any], int, int, int] | None:
        """(LaTeX placeholder, sympy placeholder, the size fields, LaTeX chars, backslashes, terms)
        of one entry (a display form not made, or an expression)."""
        size = self._size
        if isinstance(e, Shown):
            est = size.held(e)
            if est is None:
                return None
            latex, backslashes, text, terms = est
            stats = e.plain() if latex > SUMMARY_LATEX_CHARS else None
            if latex > SUMMARY_LATEX_CHARS and stats is None:  # (one term: its summary needs the made form)
                return None
            nonzero = terms
        else:
            e, stats = sp.sympify(e), None
            _, latex, backslashes, text, _ = size._node(e)
            terms, nonzero = len(sp.Add.make_args(e)), int(e != 0)
        fields: dict[str, Any] = {"size": {"terms": max(terms, 1), "latex_chars": latex, "sympy_chars": text},
                                  "big": latex > BIG_LATEX_CHARS, "rounded": False}
        if latex > SUMMARY_LATEX_CHARS:
            fields["summary"] = self.plain_summary(stats) if stats is not None else self.summary(e)
        return (size._placeholder(latex, latex + backslashes), size._placeholder(text, text), fields,
                latex, backslashes, nonzero)

    def _matrix_json(self, value: ShownMatrix, vector: bool | None, entries: list[tuple]) -> dict[str, Any]:
        """:func:`.forms.expr_json` of a matrix (:func:`.forms.matrix_json`) from its entries'
        estimates (:meth:`AnswerSize.latex`'s arithmetic for the matrix's LaTeX)."""
        rows, cols = value.shape
        size = self._size
        raw = 40 + sum(e[3] + 3 for e in entries) + 4 * rows
        latex = size._placeholder(raw, raw + 6 + sum(e[4] for e in entries) + 2 * rows)
        return matrix_json(latex, raw, [e[1] for e in entries], (rows, cols), (cols == 1 if vector is None else vector) and cols == 1,
                           [bool(e[5]) for e in entries], [e[2]["size"]["terms"] for e in entries], False,
                           lambda: [{"latex": size._placeholder(e[3], e[3] + e[4])} | e[2] for e in entries])

    def summary(self, expr: sp.Basic) -> dict[str, Any]:
        hit = self._by_id.get(id(expr))
        if hit is None:
            hit = self._by_id[id(expr)] = (expr, self._summarise(expr))
        return hit[1]


#: the step after which a small answer stops being estimated: D'Alembert's balance holds the
#: equations of motion, which the full answer shows in three steps and at its top level, so the
#: steps up to it are a steady share of every full answer measured (1/13 to 1/24 for that step
#: alone: planar arms n = 3..6, the six-axis arm, the mobile robot, the cart-pole, the Z1, the Panda)
GATE_STEP = "dalembert"
#: past :data:`GATE_STEP`, an answer is taken to be at most this many times its steps so far
#: (2.5 times the largest share measured): below the limit then, nothing more is estimated
GATE_FACTOR = 60


class AnswerLimit:
    """A limit on the size of a derivation's full answer, applied as the derivation goes: each
    step's estimated size is added as it is derived (:meth:`step`: once its steps alone are past
    the limit, nothing more need be printed), and the whole answer's is estimated once it is done
    (:meth:`check`), before anything else is printed.

    An answer far below the limit is not estimated past :data:`GATE_STEP` (the estimate costs
    10-15 % of a small derivation's CPU, on the request's path): once the steps up to it, times
    :data:`GATE_FACTOR`, are under the limit, :meth:`step` and :meth:`check` estimate nothing."""

    @classmethod
    def of(cls, model: Any, detail: str, limit_bytes: int | None) -> AnswerLimit | None:
        """The limit on ``model``'s answer with ``detail``: None for an outline (never refused)
        or without a limit."""
        return cls(model, limit_bytes) if detail == "full" and limit_bytes else None

    def __init__(self, model: Any, limit_bytes: int) -> None:
        self.size = AnswerSize(model)
        self.limit_bytes = limit_bytes
        self._steps = 0
        #: the steps' estimate once it is past the limit
        self.over: AnswerTooLarge | None = None
        #: whether the answer was found far below the limit (nothing more is estimated)
        self.small = False
        self._fed = False

    def step(self, step: Step) -> bool:
        """Add ``step``; whether the answer may still be within the limit."""
        self._fed = True
        if self.over is None and not self.small:
            self._steps += self.size.step_bytes(step)
            if self._steps > self.limit_bytes:
                self.over = AnswerTooLarge(self._steps, self.limit_bytes)
            elif step.id == GATE_STEP and self._steps * GATE_FACTOR < self.limit_bytes:
                self.small = True
        return self.over is None

    def check(self, d: Derivation) -> AnswerTooLarge | None:
        """The refusal of ``d``'s full answer (its estimated size), or None within the limit."""
        if not self._fed:  # (a derivation made before: its steps first, as if derived now)
            for step in d.steps:
                if not self.step(step) or self.small:
                    break
        if self.small:
            return None
        estimate = self.size.answer_bytes(d)
        return AnswerTooLarge(estimate, self.limit_bytes) if estimate > self.limit_bytes else None
