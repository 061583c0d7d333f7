"""Where numba keeps the compiled loops and kernels between processes (no numba, numpy or sympy
imported here: the server's settings read it)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_cache_dir"]


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/lagrangelab/numba``, else ``~/.cache/lagrangelab/numba``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "lagrangelab" / "numba"
