"""Expressions, equations and steps as JSON in the contract's shape: ``{"latex", "sympy"}``.

A scalar gives ``{"latex": "...", "sympy": "..."}``, a matrix ``{"latex", "sympy": [[...]]}``, a
vector (n×1) ``{"latex", "sympy": [...]}``. Displayed equations carry their left-hand side:
``{"lhs": "M_11", "lhs_latex": "M_{11}", "latex": "M_{11} = ...", "sympy": ...}``.

Beside those, every expression says how large it is, so that a client can decide how to show
it (a spatial arm's mass matrix has entries of thousands of characters): ``size`` (terms and
characters), ``big`` (its LaTeX is longer than :data:`BIG_LATEX_CHARS`), ``summary`` (when its
LaTeX is longer than :data:`SUMMARY_LATEX_CHARS`: its kind, number of terms, functions and
symbols, in one line and as fields), ``rounded`` (the LaTeX shows long exact fractions as
decimals of :data:`ROUNDED_DIGITS` significant digits; the ``sympy`` text stays exact) and, for
a big matrix or vector, ``entries`` (each entry's LaTeX, size and summary).

Printers in outline mode (:meth:`Printers.outline`, ``POST /api/derive`` with ``"detail":
"outline"``) print only the small expressions: one whose tree has more than :data:`DEFER_NODES`
nodes (counted before anything is printed) is sent by what can be known without printing it
(``size``, ``summary``) and ``"deferred"``: a :class:`Pending` that prints it in full when asked
(:mod:`.outline` names each by its path in the answer).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from typing import Any

import sympy as sp

from lagrangelab.core.output.adopted import Adopted
from lagrangelab.core.output.memo_printers import ROUNDED_DIGITS, MemoLatex, MemoStr
from lagrangelab.core.output.memo_printers import flat as _flat
from lagrangelab.core.symbolic.records import Equation, Step
from lagrangelab.core.symbolic.shown import (
    LONG_DENOMINATOR,
    PlainStats,
    Shown,
    ShownMatrix,
    is_zero_form,
    made,
)

__all__ = ["DEFER_NODES", "Pending", "Printers", "expr_json", "equation_json", "matrix_json", "step_json", "symbol_roles", "christoffel_json", "BIG_LATEX_CHARS",
           "SUMMARY_LATEX_CHARS", "ROUNDED_DIGITS"]

#: an expression whose LaTeX is longer than this is ``big``: a page shows it collapsed, by its
#: summary (about three lines of display math)
BIG_LATEX_CHARS = 1000
#: an expression or matrix entry whose LaTeX is longer than this carries a ``summary`` (in a big
#: matrix, a page collapses these entries)
SUMMARY_LATEX_CHARS = 160
#: in an outline, an expression whose tree has more nodes than this (each occurrence of a
#: subtree counted, as printing visits it; atoms count 1) is deferred, not printed. The largest
#: expression of a planar three-link arm has 308 (1961 LaTeX characters), so its outline is its
#: full answer; the six-axis arm's deferred entries have 5000 LaTeX characters and more.
DEFER_NODES = 400
#: a fraction is shown rounded when its denominator exceeds this
_LONG_DENOMINATOR = LONG_DENOMINATOR
#: the symbol roles of a summary in their order, with their names in its text
_ROLES = {"coordinate": "coordinates", "rate": "rates", "acceleration": "accelerations",
          "parameter": "parameters", "input": "inputs", "time": "time", "other": "symbols"}
_TRIG = ("sin", "cos", "tan")


def _plain(e: sp.Basic) -> bool:
    """A factor that holds no number to round: a symbol, a function of symbols, or a power of
    one of those to an integer."""
    if e.is_Pow:
        return e.exp.is_Integer and _plain(e.base)
    return e.is_Symbol or (isinstance(e, sp.Function) and all(a.is_Symbol for a in e.args))


def _shows_rounded(scan: Any) -> bool:
    """Whether the LaTeX of a scanned expression shows rounded numbers: long fractions as
    decimals, or floats (a floating-point derivation's) to :data:`ROUNDED_DIGITS` digits."""
    return bool(scan.long) or bool(scan.floats)


def _rounded(value: sp.Basic, sub: dict, terms_memo: dict[sp.Basic, sp.Basic]) -> sp.Basic:
    """``value.xreplace(sub)`` (each long fraction its decimal) for display only. An expanded
    sum of monomials c·Π f^e, as the entries of a numeric arm are (thousands of terms), has its
    coefficients replaced term by term, each term and the sum assembled from their parts as they
    stand (the coefficient stays a Mul's first argument; the LaTeX printer orders a sum's terms
    itself): rebuilding the whole tree with every sum re-sorted and every product re-flattened
    took seconds there. Anything else: ``xreplace``.

    A term's display form depends on the term alone (``sub`` holds every long fraction of
    ``value``, so each of the term's, and nothing else can match them), so it is remembered in
    ``terms_memo`` across the expressions of a derivation, which share terms (the Z1's
    entries: 216,000 terms, 92,000 distinct): each is rounded once, and every expression shows
    the same object for it, which the printers' memos then meet by identity."""
    if not value.is_Add:
        return value.xreplace(sub)
    terms = []
    for t in value.args:
        shown = terms_memo.get(t)
        if shown is None:
            shown = terms_memo[t] = _rounded_term(t, sub)
        terms.append(shown)
    return sp.Add._from_args(terms)


def _rounded_term(t: sp.Basic, sub: dict) -> sp.Basic:
    """One term of :func:`_rounded`'s sum, its long fractions replaced by ``sub``."""
    if t.is_Rational:
        return sub.get(t, t)  # type: ignore[no-any-return]
    c, rest = t.as_coeff_Mul()
    factors = rest.args if rest.is_Mul else (rest,)
    if not all(_plain(f) for f in factors):
        return t.xreplace(sub)
    if c in sub:
        return sp.Mul._from_args((sub[c], *factors))
    return t


class _Scan:
    """What one pass over an expression tree finds (each shared subtree visited once): its
    symbols, the symbols in the arguments of each function, and the exact fractions too long
    to show.

    Subtrees are told apart by identity, not by sympy's ``==``: a derivation's trees share
    their subtrees as objects, and a set of sympy expressions hashes each node in Python and
    compares equal but distinct ones node by node (the Panda's outline: 30 million
    ``Basic.__hash__`` calls). An equal subtree met as another object is walked again, which
    finds the same things."""

    __slots__ = ("floats", "functions", "long", "symbols")

    def __init__(self, expr: sp.Basic) -> None:
        symbols: set[sp.Basic] = set()
        functions: dict[str, set[sp.Basic]] = {}
        long: set[sp.Rational] = set()
        floats = False
        stack, seen = [expr], set()
        while stack:
            e = stack.pop()
            if e.is_Symbol:
                symbols.add(e)
            elif e.is_Rational:
                if e.q > _LONG_DENOMINATOR:
                    long.add(e)
            elif e.is_Float:  # a floating-point derivation's coefficients: printed rounded
                floats = True
            elif not e.is_Atom and id(e) not in seen:
                seen.add(id(e))
                if isinstance(e, sp.Function):
                    functions.setdefault(type(e).__name__, set()).update(e.free_symbols)
                stack.extend(e.args)
        self.symbols, self.functions, self.long, self.floats = symbols, functions, long, floats


class Pending:
    """A part of an outline not printed yet: ``make()`` gives its full JSON (or sympy text)."""

    __slots__ = ("make",)

    def __init__(self, make: Callable[[], Any]) -> None:
        self.make = make


def _tree_nodes(expr: sp.Basic, memo: dict[int, tuple[sp.Basic, int]]) -> int:
    """Nodes of ``expr``'s tree, each occurrence of a shared subtree counted (what printing
    visits); each distinct subtree object is counted once, remembered in ``memo`` by its
    identity (with the object, which keeps the identity its own; see :class:`_Scan` for why
    not by sympy's ``==``: equal trees have equal counts, so the count is the same)."""
    stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
    while stack:
        e, ready = stack.pop()
        key = id(e)
        if key in memo:
            continue
        args = e.args
        if not args:
            memo[key] = (e, 1)
        elif ready:
            memo[key] = (e, 1 + sum(memo[id(a)][1] for a in args))
        else:
            stack.append((e, True))
            stack.extend((a, False) for a in args if id(a) not in memo)
    return memo[id(expr)][1]


class Printers:
    """LaTeX (with the model's symbol names) and sympy-syntax printing, memoised for one derivation.

    The sympy syntax is :func:`.expressions.to_sympy_string`'s (``sstr`` with ``order="none"``),
    which round-trips the parser. ``roles`` (symbol name → ``coordinate``, ``rate``,
    ``acceleration``, ``parameter``, ``input`` or ``time``) sorts the symbols of a summary;
    :meth:`for_model` fills it from a model.
    """

    def __init__(self, names: dict, roles: dict[str, str] | None = None) -> None:
        self.names = names
        self.roles = dict(roles or {})
        self._latex = MemoLatex({"symbol_names": names})
        self._str = MemoStr({"order": "none"})
        self._str.share_shapes(self._latex)
        self._scans: dict[sp.Basic, _Scan] = {}
        self._summaries: dict[sp.Basic, dict[str, Any]] = {}
        self._shown: dict[sp.Basic, tuple[sp.Basic, bool]] = {}
        self._shown_terms: dict[sp.Basic, sp.Basic] = {}  # (:func:`_rounded`'s memo)
        self._decimals: dict[sp.Rational, sp.Float] = {}  # (a long fraction's decimal shown)
        self._nodes: dict[int, tuple[sp.Basic, int]] = {}
        #: in outline mode, the node count past which an expression is deferred (None: print all)
        self.defer_nodes: int | None = None
        #: the full printers these share their memos with (themselves unless made by outline())
        self.base = self
        #: texts printed elsewhere (:mod:`.printed_steps`: the worker's printer process) of objects these
        #: printers' derivation holds, by ``id``
        self.adopted = Adopted()

    def recipe(self) -> tuple[dict, dict[str, str], int | None]:
        """What printers like these are made of (their memos aside), for another process:
        :meth:`from_recipe` makes them."""
        return self.names, self.roles, self.defer_nodes

    @classmethod
    def from_recipe(cls, recipe: tuple[dict, dict[str, str], int | None]) -> Printers:
        names, roles, defer_nodes = recipe
        out = cls(names, roles)
        return out if defer_nodes is None else out.outline_at(defer_nodes)

    def outline(self) -> Printers:
        """These printers in outline mode (:data:`DEFER_NODES`), sharing their memos: what the
        outline prints, the full answer does not print again."""
        return self.outline_at(DEFER_NODES)

    def outline_at(self, defer_nodes: int) -> Printers:
        out = copy.copy(self)
        out.defer_nodes = defer_nodes
        return out

    def nodes(self, expr: sp.Basic) -> int:
        return _tree_nodes(expr, self._nodes)

    def deferred(self, value: Any) -> bool:
        """Whether ``value`` is left out of an outline (never in full mode); a display form not
        made (:class:`.shown.Shown`) is not made to know it when its element tells."""
        if self.defer_nodes is None:
            return False
        if isinstance(value, Shown):
            stats = value.plain()
            return stats.nodes > self.defer_nodes if stats is not None else self.deferred(value.value)
        return isinstance(value, sp.Basic) and self.nodes(value) > self.defer_nodes

    def sympy_text(self, value: Any) -> str | Pending:
        """The sympy text of ``value``, or in an outline a :class:`Pending` one when it is large."""
        if self.deferred(value):
            return Pending(lambda: self.base.sympy(made(value)))
        held = self.held_json(value, None) if isinstance(value, Shown) else None
        return held["sympy"] if held is not None else self.sympy(made(value))

    @classmethod
    def for_model(cls, model: Any) -> Printers:
        """The printers of ``model``'s derivation: its LaTeX names and the role of each symbol."""
        return cls(model.latex_names, symbol_roles(model))

    def latex(self, value: Any) -> str:
        hit = self.adopted.latex.get(id(value))
        return hit if hit is not None else self._latex.doprint(self.shown(value)[0])

    def sympy(self, value: Any) -> str:
        hit = self.adopted.sympy.get(id(value))
        return hit if hit is not None else self._str.doprint(value)

    def adopt(self, values: list[Any], latex: list[str | None], sympy: list[str | None],
              sizes: list[dict[str, Any] | None]) -> None:
        """Take ``latex[i]``, ``sympy[i]`` and ``sizes[i]`` (what :func:`expr_json` says of its
        size) as those of ``values[i]`` (None: not given), made by printers like these of the
        same objects elsewhere (copies of them, in the worker's printer process); keyed by identity, the objects kept
        alive here so that no other takes their ``id``."""
        self.adopted.take(values, latex, sympy, sizes)

    def held_json(self, value: Any, vector: bool | None) -> dict[str, Any] | None:
        """What :func:`expr_json` says of a display form not made yet (a :class:`.shown.Shown`
        or :class:`.shown.ShownMatrix`) without making it, or None: made and printed (these
        printers: unless its texts were adopted, printed by the printer process; an estimate's,
        :mod:`.answer_size`, reads the form's element)."""
        if isinstance(value, Shown):
            return self.adopted.scalar(value)
        taken = self.adopted.matrix(value) if isinstance(value, ShownMatrix) else None
        if taken is None:
            return None
        latex, texts, sizes, entries = taken
        return matrix_json(latex, len(latex), texts, value.shape, (value.cols == 1 if vector is None else vector) and value.cols == 1,
                           [not is_zero_form(e) for e in value.entries], [z["size"]["terms"] for z in sizes],
                           any(z["rounded"] for z in sizes), lambda: [{"latex": t} | z for t, z in zip(entries, sizes, strict=True)])

    def size_json(self, expr: Any) -> dict[str, Any] | None:
        """What :func:`expr_json` says of the size of ``expr`` (a scalar), or None."""
        return _size_json(self, expr, self.latex(expr), self.sympy(expr)) if isinstance(expr, sp.Basic) else None

    def scan(self, expr: sp.Basic) -> _Scan:
        hit = self._scans.get(expr)
        if hit is None:
            hit = self._scans[expr] = _Scan(expr)
        return hit

    def shown(self, value: Any) -> tuple[Any, bool]:
        """``value`` as displayed, and whether it was rounded: exact fractions with long
        denominators (a URDF's decimals multiplied out, 1600000000000000026666666666666667/10**35)
        become decimals of :data:`ROUNDED_DIGITS` significant digits. The sympy text keeps the
        exact value."""
        if isinstance(value, sp.MatrixBase):
            entries = [self.shown(e) for e in _flat(value)]
            if not any(r for _, r in entries):
                return value, False
            return value.__class__(value.rows, value.cols, [e for e, _ in entries]), True
        if not isinstance(value, sp.Basic) or (value.is_Atom and not value.is_Rational) or id(value) in self.adopted.plain:
            return value, False
        hit = self._shown.get(value)
        if hit is None:
            scan = self.scan(value)
            long = scan.long
            shown = _rounded(value, {r: self._decimal(r) for r in long}, self._shown_terms) if long else value
            hit = self._shown[value] = (shown, _shows_rounded(scan))
        return hit

    def _decimal(self, r: sp.Rational) -> sp.Float:
        """``Float(r, ROUNDED_DIGITS)``, made once per fraction (the same coefficients recur in
        many entries)."""
        hit = self._decimals.get(r)
        if hit is None:
            hit = self._decimals[r] = sp.Float(r, ROUNDED_DIGITS)
        return hit

    def role(self, name: str) -> str:
        if name in self.roles:
            return self.roles[name]
        return "acceleration" if name.endswith("_ddot") else "rate" if name.endswith("_dot") else "other"

    def summary(self, expr: sp.Basic) -> dict[str, Any]:
        """What ``expr`` is, in one line (``text``) and as fields: its ``kind`` (sum, product,
        power, function, expression) with its number of ``terms`` (factors of a product), its
        ``functions`` with the symbols in their arguments, and its ``symbols`` by role."""
        hit = self._summaries.get(expr)
        if hit is None:
            hit = self._summaries[expr] = self._summarise(expr)
        return hit

    def plain_summary(self, stats: PlainStats) -> dict[str, Any]:
        """The :meth:`summary` of a display form not made (a sum: :meth:`.shown.Shown.plain`)."""
        return self._summary("sum", f"sum of {stats.terms} terms", stats.terms, stats.functions, stats.symbols)

    def _summarise(self, expr: sp.Basic) -> dict[str, Any]:
        scan = self.scan(expr)
        count = len(expr.args) if expr.is_Add or expr.is_Mul else 1
        if expr.is_Add:
            kind, text = "sum", f"sum of {count} terms"
        elif expr.is_Mul:
            kind, text = "product", f"product of {count} factors"
            sums = [len(a.args) for a in expr.args if a.is_Add]
            if sums:
                text += f", the largest a sum of {max(sums)} terms"
        elif expr.is_Pow:
            kind, text = "power", "power"
        elif isinstance(expr, sp.Function):
            kind, text = "function", f"{type(expr).__name__} of a sum" if expr.args[0].is_Add else type(expr).__name__
        else:
            kind, text = "expression", "expression"
        return self._summary(kind, text, count, scan.functions, scan.symbols)

    def _summary(self, kind: str, text: str, count: int, found: dict[str, Any], found_symbols: Any) -> dict[str, Any]:
        """A summary from its ``kind``, first words and count, the functions with the symbols
        in their arguments and the symbols found."""
        functions = {f: _sorted_names(syms) for f, syms in sorted(found.items())}
        trig = [f for f in _TRIG if f in functions]
        groups = [("/".join(trig), _sorted_names({s for f in trig for s in functions[f]}))] if trig else []
        groups += [(f, args) for f, args in functions.items() if f not in _TRIG]
        if groups:
            text += " in " + ", ".join(f"{f} of {_names_text(args)}" if args else f for f, args in groups)
        by_role: dict[str, list[str]] = {}
        for name in _sorted_names(found_symbols):
            by_role.setdefault(self.role(name), []).append(name)
        symbols = {role: by_role[role] for role in _ROLES if role in by_role}
        if symbols:
            text += "; " + "; ".join(f"{_ROLES[role]} {_names_text(names)}" for role, names in symbols.items())
        return {"text": text, "kind": kind, "terms": count, "functions": functions, "symbols": symbols}


def symbol_roles(model: Any) -> dict[str, str]:
    """Symbol name → its role in ``model``: coordinate, rate, acceleration, parameter, input, time."""
    roles = {str(s): "parameter" for s in model.parameters}
    roles |= {str(s): "input" for s in model.inputs}
    speeds = getattr(model, "speeds", None)
    if speeds is not None:
        roles |= {str(s): "input" for s in speeds.inputs}
        roles |= {str(s): "rate" for s in speeds.nu} | {str(s): "acceleration" for s in speeds.nu_dot}
    roles |= {str(s): "coordinate" for s in model.q}
    roles |= {str(s): "rate" for s in model.qd} | {str(s): "acceleration" for s in model.qdd}
    roles[str(model.t)] = "time"
    return roles


def _sorted_names(symbols: Any) -> list[str]:
    """Names in natural order (j2 before j10); a symbol's is its ``name`` (what ``str`` prints
    of a ``Symbol``, without making a printer for it)."""
    return sorted((s.name if type(s) is sp.Symbol else str(s) for s in symbols), key=lambda n: [(0, int(p), "") if p.isdigit() else (1, 0, p)
                                                            for p in re.split(r"(\d+)", n)])


def _names_text(names: list[str], most: int = 6) -> str:
    if len(names) <= most:
        return ", ".join(names)
    return ", ".join(names[:most - 1]) + f" and {len(names) - most + 1} more"


def _size_json(pr: Printers, expr: Any, latex: str, sympy: str) -> dict[str, Any]:
    """``size``, ``big``, ``rounded`` and (past :data:`SUMMARY_LATEX_CHARS`) ``summary`` of one
    scalar expression."""
    adopted = pr.adopted.sizes.get(id(expr))
    if adopted is not None:
        return dict(adopted)
    out: dict[str, Any] = {
        "size": {"terms": len(sp.Add.make_args(expr)), "latex_chars": len(latex), "sympy_chars": len(sympy)},
        "big": len(latex) > BIG_LATEX_CHARS,
        "rounded": pr.shown(expr)[1],
    }
    if len(latex) > SUMMARY_LATEX_CHARS:
        out["summary"] = pr.summary(expr)
    return out


def _entry_json(pr: Printers, e: sp.Basic) -> dict[str, Any]:
    """One entry of a big matrix: ``{"latex", "size", "big", "rounded", "summary"?}``."""
    entry_latex = pr.latex(e)
    return {"latex": entry_latex} | _size_json(pr, e, entry_latex, pr.sympy(e))


def _deferred_json(pr: Printers, expr: sp.Basic, make: Callable[[], Any]) -> dict[str, Any]:
    """A large expression in an outline: what is known without printing it (its terms, its
    nodes, its summary, whether its LaTeX would round) and ``deferred``, its printed form."""
    return {"size": {"terms": len(sp.Add.make_args(expr)), "nodes": pr.nodes(expr)}, "big": True,
            "rounded": _shows_rounded(pr.scan(expr)), "summary": pr.summary(expr), "deferred": Pending(make)}


def _plain_deferred(pr: Printers, value: Any) -> PlainStats | None:
    """The :class:`.shown.PlainStats` of a display form not made yet (:class:`.shown.Shown`)
    that an outline defers, read without making it; None: anything else (made when printed)."""
    if pr.defer_nodes is None or not isinstance(value, Shown):
        return None
    stats = value.plain()
    return stats if stats is not None and stats.nodes > pr.defer_nodes else None


def _plain_json(pr: Printers, stats: PlainStats, make: Callable[[], Any]) -> dict[str, Any]:
    """:func:`_deferred_json` of a display form not made, from its :class:`.shown.PlainStats`:
    the same fields and values as of the form made."""
    return {"size": {"terms": stats.terms, "nodes": stats.nodes}, "big": True, "rounded": stats.rounded,
            "summary": pr.plain_summary(stats), "deferred": Pending(make)}


def _matrix_outline(pr: Printers, value: Any, vector: bool | None) -> dict[str, Any]:
    """A matrix with large entries, by its structure: shape, nonzero count, every entry (the
    small ones printed as in a big matrix's ``entries`` and with their ``sympy`` text, the large
    ones deferred); the whole matrix's LaTeX and sympy text deferred. (``value``: a sympy matrix
    or a :class:`.shown.ShownMatrix`, whose deferred entries are not made.)"""
    rows, cols = value.shape
    full = pr.base

    def whole(e: Any) -> Callable[[], dict[str, Any]]:
        return lambda: _entry_json(full, made(e)) | {"sympy": full.sympy(made(e))}

    entries, nonzero, terms, nodes = [], 0, 0, 0
    for e in (value.entries if isinstance(value, ShownMatrix) else _flat(value)):
        stats = _plain_deferred(pr, e)
        if stats is not None:
            entries.append(_plain_json(pr, stats, whole(e)))
            nonzero, terms, nodes = nonzero + 1, terms + stats.terms, nodes + stats.nodes
            continue
        e = made(e)
        entries.append(_deferred_json(pr, e, whole(e)) if pr.deferred(e) else _entry_json(pr, e) | {"sympy": pr.sympy(e)})
        if e != 0:
            nonzero, terms = nonzero + 1, terms + len(sp.Add.make_args(e))
        nodes += pr.nodes(e)
    size = {"rows": rows, "cols": cols, "nonzero": nonzero, "terms": terms, "nodes": nodes}
    is_vector = (cols == 1 if vector is None else vector) and cols == 1
    return {"shape": [rows, cols], "size": size, "big": True, "rounded": any(en["rounded"] for en in entries),
            "entries": entries if is_vector else [entries[i * cols:(i + 1) * cols] for i in range(rows)],
            "deferred": Pending(lambda: expr_json(made(value), full, vector))}


def matrix_json(latex: str, latex_chars: int, texts: list[str], shape: tuple[int, int], column: bool,
                nonzero: list[bool], terms: list[int], rounded: bool,
                entries: Callable[[], list[dict[str, Any]]]) -> dict[str, Any]:
    """:func:`expr_json` of a matrix from its LaTeX (``latex_chars`` long), its entries' sympy
    texts, which are nonzero and their terms: ``sympy`` a list for a ``column`` vector, else
    rows; ``shape``, ``size``, ``big``, ``rounded``; for a big one also ``entries()``, each
    ``{"latex", "size", "big", "rounded", "summary"?}``. (The printed matrix here, and the forms
    the printer process printed, :meth:`Printers.held_json`, and the size estimate, :mod:`.answer_size`.)"""
    rows, cols = shape
    size = {"rows": rows, "cols": cols, "nonzero": sum(nonzero),
            "terms": sum(t for t, nz in zip(terms, nonzero, strict=True) if nz),
            "latex_chars": latex_chars, "sympy_chars": sum(len(t) for t in texts)}
    big = latex_chars > BIG_LATEX_CHARS
    out: dict[str, Any] = {"latex": latex, "sympy": texts if column else [texts[i * cols:(i + 1) * cols] for i in range(rows)],
                           "shape": [rows, cols], "size": size, "big": big, "rounded": rounded}
    if big:
        shown = entries()
        size["largest_entry_latex_chars"] = max(en["size"]["latex_chars"] for en in shown)
        out["entries"] = shown if column else [shown[i * cols:(i + 1) * cols] for i in range(rows)]
    return out


def _printers(names: dict | Printers) -> Printers:
    return names if isinstance(names, Printers) else Printers(names)


def christoffel_json(c: Any, ijk: tuple[int, int, int], pr: Printers) -> dict[str, Any]:
    """One Christoffel symbol ``c`` (an expression, or its display form not made yet)."""
    stats = _plain_deferred(pr, c)
    if stats is not None:
        return {"ijk": list(ijk)} | _plain_json(pr, stats, lambda: christoffel_json(c, ijk, pr.base))
    held = pr.held_json(c, None) if isinstance(c, Shown) else None
    if held is not None:
        return {"ijk": list(ijk), "latex": f"c_{{{''.join(map(str, ijk))}}} = " + held["latex"]} | {
            k: v for k, v in held.items() if k not in ("latex", "sympy")}
    c = made(c)
    if pr.deferred(c):
        return {"ijk": list(ijk)} | _deferred_json(pr, c, lambda: christoffel_json(c, ijk, pr.base))
    latex, text = pr.latex(c), pr.sympy(c)
    return {"ijk": list(ijk), "latex": f"c_{{{''.join(map(str, ijk))}}} = " + latex} | _size_json(pr, c, latex, text)


def expr_json(value: Any, names: dict | Printers, vector: bool | None = None) -> dict[str, Any]:
    """``{"latex", "sympy"}`` of an expression, vector or matrix (``names``: the model's LaTeX
    names, or the :class:`Printers` of the derivation being serialised), with its ``size``,
    ``big``, ``rounded``, ``summary`` (a long scalar) or ``shape`` and ``entries`` (a big matrix)."""
    pr = _printers(names)
    if isinstance(value, ShownMatrix):
        if any(_plain_deferred(pr, e) is not None for e in value.entries):
            return _matrix_outline(pr, value, vector)
        held = pr.held_json(value, vector)
        if held is not None:
            return held
        value = value.value
    elif isinstance(value, Shown):
        stats = _plain_deferred(pr, value)
        if stats is not None:
            return _plain_json(pr, stats, lambda: expr_json(value.value, pr.base))
        held = pr.held_json(value, vector)
        if held is not None:
            return held
        value = value.value
    if isinstance(value, sp.MatrixBase):
        if pr.defer_nodes is not None and any(pr.deferred(e) for e in _flat(value)):
            return _matrix_outline(pr, value, vector)
        items = _flat(value)
        latex = pr.latex(value)
        return matrix_json(latex, len(latex), [pr.sympy(e) for e in items], value.shape,
                           (value.cols == 1 if vector is None else vector) and value.cols == 1,
                           [e != 0 for e in items], [len(sp.Add.make_args(e)) for e in items], pr.shown(value)[1],
                           lambda: [_entry_json(pr, e) for e in items])
    value = sp.sympify(value)
    if pr.deferred(value):
        return _deferred_json(pr, value, lambda: expr_json(value, pr.base))
    latex, text = pr.latex(value), pr.sympy(value)
    return {"latex": latex, "sympy": text} | _size_json(pr, value, latex, text)


def equation_json(eq: Equation, names: dict | Printers) -> dict[str, Any]:
    """An equation ``lhs = rhs`` shown: its left-hand side's name and LaTeX, the whole equation's
    LaTeX, the right-hand side's sympy text and what :func:`expr_json` says of its size (in an
    outline, a large right-hand side: the equation deferred, without ``latex`` and ``sympy``)."""
    pr = _printers(names)
    body = expr_json(eq.form, pr)  # (a display form not made yet: made here unless the outline defers it)
    if "deferred" in body:
        out = {"lhs": eq.lhs, "lhs_latex": eq.lhs_latex} | body
        out["deferred"] = Pending(lambda: equation_json(eq, pr.base))
        if eq.note:
            out["note"] = eq.note
        return out
    out = {
        "lhs": eq.lhs,
        "lhs_latex": eq.lhs_latex,
        "latex": f"{eq.lhs_latex} = {body['latex']}",
        "sympy": body["sympy"],
    }
    out |= {k: v for k, v in body.items() if k not in out}
    if eq.note:
        out["note"] = eq.note
    return out


def step_json(step: Step, names: dict | Printers) -> dict[str, Any]:
    names = _printers(names)
    return {
        "id": step.id,
        "title": step.title,
        "text": step.text,
        "equations": [equation_json(e, names) for e in step.equations],
        "seconds": round(step.seconds, 4),
    }
