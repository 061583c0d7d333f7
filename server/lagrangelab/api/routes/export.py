"""POST /api/export/latex and POST /api/export/python: a derivation as a download.

Both take the body of ``POST /api/derive`` (``{"model": "<id>" or {model}}``). The LaTeX is a
standalone ``.tex`` document of every step; the Python is a numpy module with M(q), C(q, q̇),
g(q), the energies and forward/inverse dynamics, printed by sympy from the derivation (no user
text is evaluated).
"""

from __future__ import annotations

import re

from fastapi import APIRouter
from fastapi.responses import Response

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import DeriveRequest
from lagrangelab.core.output.export import latex_document, python_module

router = APIRouter(prefix="/api/export", tags=["export"], route_class=OneHopRoute)


def _download(text: str, name: str, suffix: str, media_type: str) -> Response:
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", name or "model")[:60] or "model"
    return Response(text, media_type=media_type,
                    headers={"Content-Disposition": f'attachment; filename="{stem}{suffix}"'})


@router.post("/latex", response_class=Response, responses={200: {"content": {"application/x-tex": {}}}})
def create_latex_export(body: DeriveRequest, service: ServiceDep) -> Response:
    """The step-by-step derivation as a LaTeX document (compiles with pdflatex)."""
    derivation = service.derive_json(body.model)
    return _download(latex_document(derivation), derivation.get("model", "model"), ".tex", "application/x-tex")


@router.post("/python", response_class=Response, responses={200: {"content": {"text/x-python": {}}}})
def create_python_export(body: DeriveRequest, service: ServiceDep) -> Response:
    """A numpy module with M(q), C(q, qd), g(q) and forward dynamics of the model."""
    d = service.derive(body.model)
    return _download(python_module(d), d.model.name, "_dynamics.py", "text/x-python")
