"""A derivation written out for use elsewhere: a LaTeX document and a numpy Python module.

:func:`latex_document` assembles the step-by-step derivation (the JSON of
:func:`~lagrangelab.core.output.serialize.derivation_json`) into a standalone ``.tex`` file;
:func:`python_module` prints the symbolic M(q), C(q, q̇), g(q) (and the damping term, the
energies) with sympy's numpy printer into a module whose forward dynamics solves

.. math:: M(q)\\,\\ddot q = \\tau - C(q, \\dot q)\\,\\dot q - g(q) - \\partial D/\\partial \\dot q .

Only sympy expressions produced by the derivation are printed; no user text is evaluated, and
every name that reaches the generated source is checked to be a plain Python identifier.
No web imports here.
"""

from __future__ import annotations

import keyword
import re
from datetime import date
from typing import Any

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from lagrangelab import __version__
from lagrangelab.core.errors import ModelError
from lagrangelab.core.symbolic.derivation import Derivation

__all__ = ["latex_document", "python_module", "latex_text"]

# ---- LaTeX -------------------------------------------------------------------------------------

_TEXT_ESCAPES = {
    "\\": r"\textbackslash{}", "{": r"\{", "}": r"\}", "#": r"\#", "%": r"\%", "&": r"\&",
    "_": r"\_", "^": r"\^{}", "~": r"\~{}", "<": r"\textless{}", ">": r"\textgreater{}",
}
#: Unicode that the engine's step texts use, as math (wrapped in ``\ensuremath``).
_UNICODE_MATH = {
    "δ": r"\delta", "∂": r"\partial", "τ": r"\tau", "ω": r"\omega", "Σ": r"\Sigma", "σ": r"\sigma",
    "θ": r"\theta", "φ": r"\varphi", "ψ": r"\psi", "λ": r"\lambda", "μ": r"\mu", "ν": r"\nu",
    "η": r"\eta", "α": r"\alpha", "β": r"\beta", "γ": r"\gamma", "ρ": r"\rho", "π": r"\pi",
    "Ω": r"\Omega", "Δ": r"\Delta", "Γ": r"\Gamma", "Λ": r"\Lambda", "Φ": r"\Phi", "Ψ": r"\Psi",
    "ᵀ": r"^{\top}", "⊤": r"^{\top}", "−": "-", "×": r"\times", "·": r"\cdot", "≠": r"\neq",
    "≈": r"\approx", "≤": r"\leq", "≥": r"\geq", "→": r"\to", "⇒": r"\Rightarrow", "∈": r"\in",
    "∑": r"\sum", "√": r"\surd", "∞": r"\infty", "½": r"\tfrac12", "²": "^{2}", "³": "^{3}",
    "₁": "_{1}", "₂": "_{2}", "₃": "_{3}", "ₖ": "_{k}", "ᵢ": "_{i}", "ⱼ": "_{j}", "∘": r"\circ",
    "‖": r"\|", "±": r"\pm", "⋅": r"\cdot", "∀": r"\forall", "≡": r"\equiv",
}
_TEXT_UNICODE = {"—": "---", "–": "--", "‘": "`", "’": "'", "“": "``", "”": "''", "…": r"\ldots{}", "\u00a0": "~"}
_COMBINING = {"\u0307": r"\dot", "\u0308": r"\ddot"}


def latex_text(text: str) -> str:
    """Plain or lightly marked-up text (``$…$`` math, ``**bold**``, `` `code` ``) as LaTeX.

    >>> latex_text("δW = Σ F_i · δr_i, with q̇ and $x_1$")
    '\\\\ensuremath{\\\\delta}W = \\\\ensuremath{\\\\Sigma} F\\\\_i \\\\ensuremath{\\\\cdot} \\\\ensuremath{\\\\delta}r\\\\_i, with \\\\ensuremath{\\\\dot{q}} and $x_1$'
    """
    out: list[str] = []
    for k, part in enumerate(re.split(r"(\$\$.+?\$\$|\$[^$]+\$)", text or "", flags=re.S)):
        if k % 2 == 1:
            out.append(part)  # math stays TeX
            continue
        for j, chunk in enumerate(re.split(r"(`[^`]*`)", part)):
            if j % 2 == 1:
                out.append(r"\texttt{" + _escape_plain(chunk[1:-1]) + "}")
            else:
                chunk = re.sub(r"\*\*(.+?)\*\*", lambda m: "\x00" + m.group(1) + "\x01", chunk)
                out.append(_escape_plain(chunk).replace("\x00", r"\textbf{").replace("\x01", "}"))
    return "".join(out)


def _escape_plain(text: str) -> str:
    out: list[str] = []
    i = 0
    while i < len(text):
        ch = text[i]
        nxt = text[i + 1] if i + 1 < len(text) else ""
        if nxt in _COMBINING:
            base = _UNICODE_MATH.get(ch, ch if ch.isascii() and ch.isalnum() else "{}")
            out.append(r"\ensuremath{" + _COMBINING[nxt] + "{" + base + "}}")
            i += 2
            continue
        if ch in _TEXT_ESCAPES:
            out.append(_TEXT_ESCAPES[ch])
        elif ch in _UNICODE_MATH:
            out.append(r"\ensuremath{" + _UNICODE_MATH[ch] + "}")
        elif ch in _TEXT_UNICODE:
            out.append(_TEXT_UNICODE[ch])
        elif ch in _COMBINING:
            pass
        elif ch.isascii() or ch in "äöüÄÖÜéèàçñß":
            out.append(ch)
        else:
            out.append("?")
        i += 1
    return "".join(out)


def latex_document(derivation: dict[str, Any]) -> str:
    """A standalone LaTeX document of the derivation (``derivation_json`` output).

    One section per step: its title, its text and its equations, each in a ``dmath*``-free
    ``equation*`` (amsmath only, so any TeX distribution compiles it).
    """
    title = latex_text(derivation.get("title") or derivation.get("model") or "Model")
    coords = ", ".join(derivation.get("coordinates", []))
    lines = [
        r"\documentclass[a4paper,11pt]{article}",
        r"\usepackage[utf8]{inputenc}",
        r"\usepackage[T1]{fontenc}",
        r"\usepackage{amsmath,amssymb}",
        r"\usepackage[margin=2cm]{geometry}",
        r"\allowdisplaybreaks",
        r"\setcounter{MaxMatrixCols}{20}",
        r"\title{Equations of motion: " + title + "}",
        r"\author{Lagrange Lab " + latex_text(__version__) + "}",
        r"\date{" + date.today().isoformat() + "}",
        r"\begin{document}",
        r"\maketitle",
        "",
        r"\noindent Generalized coordinates: \texttt{" + latex_text(coords) + "}. "
        r"Each step below follows from the previous one by the Euler--Lagrange method; "
        r"the equations are as derived (and simplified) by the engine.",
        "",
    ]
    for step in derivation.get("steps", []):
        lines.append(r"\section{" + latex_text(step.get("title", step.get("id", ""))) + "}")
        if step.get("text"):
            lines.append(latex_text(step["text"]))
            lines.append("")
        for eq in step.get("equations", []):
            tex = eq.get("latex", "")
            if not tex:
                continue
            lines.append(r"\begin{equation*}")
            lines.append(tex)
            lines.append(r"\end{equation*}")
            if eq.get("note"):
                lines.append(r"\noindent\emph{" + latex_text(eq["note"]) + "}")
                lines.append("")
    lines += [r"\end{document}", ""]
    return "\n".join(lines)


# ---- Python --------------------------------------------------------------------------------------

_RESERVED = {"numpy", "q", "qd", "tau", "params", "p", "M", "C", "g", "h", "np", "t"}


def _safe_names(symbols: list[sp.Symbol]) -> dict[sp.Symbol, sp.Symbol]:
    """Symbol → a symbol whose name is a valid, non-clashing Python identifier."""
    out: dict[sp.Symbol, sp.Symbol] = {}
    used: set[str] = set(_RESERVED)
    for sym in symbols:
        name = re.sub(r"\W", "_", str(sym))
        if not name.isidentifier() or keyword.iskeyword(name) or name in used or name.startswith("_"):
            name = "v_" + name.lstrip("_")
        while name in used:
            name += "_"
        used.add(name)
        out[sym] = sp.Symbol(name)
    return out


class _Writer:
    def __init__(self, d: Derivation) -> None:
        m = d.model
        self.d = d
        self.q, self.qd = list(m.q), list(m.qd)
        self.params = list(m.parameters)
        self.names = _safe_names(self.q + self.qd + self.params + [sp.Symbol("t")])
        self.printer = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})

    def body(self, exprs: list[sp.Expr], uses_qd: bool) -> tuple[list[str], list[str]]:
        exprs = [sp.sympify(e).xreplace(self.names) for e in exprs]
        free: set[sp.Symbol] = set().union(*(e.free_symbols for e in exprs)) if exprs else set()
        allowed = {self.names[s] for s in self.q + self.params + (self.qd if uses_qd else [])}
        if not free <= allowed:
            stray = ", ".join(sorted(str(s) for s in free - allowed))
            raise ModelError("bad_shape", f"Cannot export: the expressions involve {stray}, which is "
                             "not a coordinate, rate or parameter.", "model")
        lines = []
        if self.q:
            lines.append(f"    {', '.join(str(self.names[s]) for s in self.q)}, = q")
        if uses_qd and self.qd:
            lines.append(f"    {', '.join(str(self.names[s]) for s in self.qd)}, = qd")
        for sym in self.params:
            if self.names[sym] in free:
                lines.append(f"    {self.names[sym]} = p[{str(sym)!r}]")
        reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_x"))
        for sym, value in reps:
            lines.append(f"    {sym} = {self.printer.doprint(value)}")
        return lines, [self.printer.doprint(e) for e in reduced]

    def function(self, name: str, args: str, doc: str, exprs: list[sp.Expr], shape: tuple[int, ...] | None,
                 uses_qd: bool) -> str:
        lines = [f"def {name}({args}):", f'    """{doc}"""', "    p = {**PARAMETERS, **(params or {})}"]
        pre, values = self.body(exprs, uses_qd)
        lines += pre
        if shape is None:
            lines.append(f"    return float({values[0]})")
        elif len(shape) == 1:
            lines.append("    return numpy.array([" + ", ".join(values) + "], dtype=float)")
        else:
            rows, cols = shape
            body = ",\n        ".join("[" + ", ".join(values[i * cols:(i + 1) * cols]) + "]" for i in range(rows))
            lines.append("    return numpy.array([\n        " + body + ",\n    ], dtype=float)")
        return "\n".join(lines) + "\n"


def _plain(text: object) -> str:
    """``text`` reduced to characters that cannot end a docstring or start an escape."""
    return re.sub(r"[^\w .,:;()+-]", "", str(text))[:120]


def python_module(d: Derivation) -> str:
    """Source of a numpy module with M(q), C(q, q̇), g(q), the energies and forward dynamics."""
    m = d.model
    n = m.n
    w = _Writer(d)
    has_damping = any(e != 0 for e in d.damping_vector)
    extra_forces = any(e != 0 for e in d.external_forces)
    params = {str(k): float(v) for k, v in m.parameters.items()}
    coords = [str(s) for s in m.q]
    out = [
        f'"""Equations of motion of {_plain(m.title or m.name)}, generated by Lagrange Lab {__version__}.',
        "",
        "From its Euler-Lagrange derivation, in the canonical form",
        "",
        "    M(q) qdd + C(q, qd) qd + g(q)" + (" + d(q, qd)" if has_damping else "") + " = tau",
        "",
        f"with q = ({', '.join(coords)}) and qd, qdd its first and second time derivatives, in",
        "the model's units. ``params`` overrides PARAMETERS by name. Needs only numpy.",
        '"""',
        "",
        "import numpy",
        "",
        f"COORDINATES = {coords!r}",
        f"PARAMETERS = {params!r}",
        f"INPUTS = {[str(s) for s in m.inputs]!r}",
        "",
        "",
    ]
    parts = [
        w.function("mass_matrix", "q, params=None", "M(q), the symmetric positive-definite mass matrix.",
                   list(d.mass_matrix), (n, n), False),
        w.function("coriolis_matrix", "q, qd, params=None",
                   "C(q, qd) with C_kj = sum_i c_ijk qd_i (Christoffel symbols of the first kind).",
                   list(d.coriolis_matrix), (n, n), True),
        w.function("gravity_vector", "q, params=None", "g(q) = dV/dq.", list(d.gravity_vector), (n,), False),
        w.function("kinetic_energy", "q, qd, params=None", "T(q, qd) = 1/2 qd^T M(q) qd.",
                   [d.kinetic_energy], None, True),
        w.function("potential_energy", "q, params=None", "V(q).", [d.potential_energy], None, False),
    ]
    if has_damping:
        parts.append(w.function("damping_vector", "q, qd, params=None", "d = dD/dqd, D the Rayleigh function.",
                                list(d.damping_vector), (n,), True))
    damping = " - damping_vector(q, qd, params)" if has_damping else ""
    note = ("\n    Note: the model's external forces (they depend on inputs or time) are not included;"
            "\n    add their generalized force to tau." if extra_forces or not d.inputs_direct else "")
    if d.constraint_matrix is not None:
        note += "\n    Note: the model's constraints are not enforced here (no Lagrange multipliers)."
    parts.append(
        "def forward_dynamics(q, qd, tau, params=None):\n"
        f'    """qdd from M(q) qdd = tau - C(q, qd) qd - g(q){" - d(q, qd)" if has_damping else ""} (a linear solve).{note}\n    """\n'
        "    q = numpy.asarray(q, dtype=float)\n"
        "    qd = numpy.asarray(qd, dtype=float)\n"
        "    rhs = numpy.asarray(tau, dtype=float) - coriolis_matrix(q, qd, params) @ qd"
        f" - gravity_vector(q, params){damping}\n"
        "    return numpy.linalg.solve(mass_matrix(q, params), rhs)\n"
    )
    parts.append(
        "def inverse_dynamics(q, qd, qdd, params=None):\n"
        f'    """tau = M(q) qdd + C(q, qd) qd + g(q){" + d(q, qd)" if has_damping else ""}."""\n'
        "    q = numpy.asarray(q, dtype=float)\n"
        "    qd = numpy.asarray(qd, dtype=float)\n"
        "    return (mass_matrix(q, params) @ numpy.asarray(qdd, dtype=float)"
        f" + coriolis_matrix(q, qd, params) @ qd + gravity_vector(q, params){damping.replace(' - ', ' + ')})\n"
    )
    return "\n".join(out) + "\n\n".join(parts)
