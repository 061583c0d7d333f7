"""Server settings: command-line flags over environment variables over defaults.

Every setting has an environment variable ``LAGRANGELAB_<NAME>`` (``LAGRANGELAB_PORT=8080``,
``LAGRANGELAB_DERIVE_TIMEOUT=20``, ``LAGRANGELAB_MAX_BODIES=6``) and, for ``lagrangelab
serve``, a flag ``--<name>`` with dashes (``--derive-timeout 20``). A flag wins over the
environment, the environment over the default. No web imports here.

>>> s = Settings.from_env({"LAGRANGELAB_PORT": "9000", "LAGRANGELAB_CORS_ORIGINS": "https://a.edu"})
>>> s.port, s.cors_origins
(9000, ('https://a.edu',))
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cache
from pathlib import Path
from typing import Any

from lagrangelab.core.model.limits import ExpressionLimits, ModelLimits
from lagrangelab.core.numeric.cache_dir import default_cache_dir

__all__ = ["DEFAULT_DATA_DIR", "ENV_PREFIX", "Settings", "get_settings"]

ENV_PREFIX = "LAGRANGELAB_"
#: The data dir when neither ``--data-dir`` nor ``LAGRANGELAB_DATA_DIR`` names one: relative to the
#: working directory, so ``make serve`` and the CLI commands run from the repository share it.
DEFAULT_DATA_DIR = ".lagrangelab-data"


@dataclass(frozen=True)
class Settings:
    """Everything an instructor may tune for a class server (units in the names)."""

    host: str = field(default="127.0.0.1", metadata={"help": "address to bind (0.0.0.0 for every interface)"})
    port: int = field(default=8000, metadata={"help": "TCP port"})
    root_path: str = field(default="", metadata={"help": "path prefix when served behind a reverse proxy, e.g. /dynamics"})
    log_level: str = field(default="info", metadata={"help": "debug, info, warning or error"})
    log_requests: bool = field(default=True, metadata={"help": "log one line per request (method, path, status, ms)"})
    workers: int = field(default=2, metadata={"help": "derivation worker processes (0: derive in the server process, no limits)"})
    derive_timeout_s: float = field(default=30.0, metadata={"help": "time limit of one custom derivation, seconds", "env": "DERIVE_TIMEOUT"})
    builtin_derive_timeout_s: float = field(default=600.0, metadata={"help": "time limit of one built-in model's derivation, seconds (the 6-DOF arm takes about a minute)", "env": "BUILTIN_DERIVE_TIMEOUT"})
    check_timeout_s: float = field(default=10.0, metadata={"help": "time limit of checking one answer, seconds", "env": "CHECK_TIMEOUT"})
    worker_memory_mb: int = field(default=2048, metadata={"help": "address-space limit of a worker process, MB (0: none)"})
    max_queued: int = field(default=32, metadata={"help": "derivations waiting for a worker before new ones are refused"})
    warm_builtins: bool = field(default=False, metadata={"help": "derive the built-in models at start-up (on by default for `serve`)"})
    max_answer_mb: float = field(default=256.0, metadata={"help": "largest full derivation answer sent, MB of JSON, estimated before it is printed (past it 422 too_large naming \"detail\": \"outline\", which is never refused); 0: no limit"})
    max_body_bytes: int = field(default=1_000_000, metadata={"help": "largest request body accepted, bytes"})
    max_bodies: int = field(default=ModelLimits.max_bodies, metadata={"help": "most bodies in a posted model"})
    max_coordinates: int = field(default=ModelLimits.max_coordinates, metadata={"help": "most coordinates in a posted model"})
    max_parameters: int = field(default=ModelLimits.max_parameters, metadata={"help": "most parameters in a posted model"})
    max_expression_length: int = field(default=ExpressionLimits.max_length, metadata={"help": "longest expression string, characters"})
    max_expression_nodes: int = field(default=ExpressionLimits.max_nodes, metadata={"help": "most operations in one expression"})
    cors_origins: tuple[str, ...] = field(default=(), metadata={"help": "origins allowed by CORS, comma-separated (none by default)"})
    data_dir: str = field(default="", metadata={"help": f"folder of the class database (SQLite) and the generated secret key (default ./{DEFAULT_DATA_DIR})"})
    database_url: str = field(default="", repr=False, metadata={"help": "SQLAlchemy URL of the class database, e.g. postgresql+psycopg://user:pw@host/db (default: SQLite in the data dir)"})
    jit_cache_dir: str = field(default="", metadata={"help": "folder of the numba-compiled simulation loops, so a restarted server loads them instead of compiling (default $XDG_CACHE_HOME/lagrangelab/numba or ~/.cache/lagrangelab/numba; 'off' for none)"})
    jit_background: bool = field(default=False, metadata={"help": "compile the numba loop of a long simulation in a background process while the request runs the Python loop (on by default for `serve`)"})
    bundle_modules: bool = field(default=True, metadata={"help": "serve each page's module scripts as one bundled module (off: every module of web/js on its own, with modulepreload links, for development)"})
    secret_key: str = field(default="", repr=False, metadata={"help": "key that signs the session cookies (default: generated once into the data dir); replicas must share it"})

    # ---- construction ---------------------------------------------------------------------
    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, **overrides: Any) -> Settings:
        """Defaults, then ``LAGRANGELAB_*`` variables, then ``overrides`` (those not None)."""
        env = os.environ if environ is None else environ
        values: dict[str, Any] = {}
        for f in fields(cls):
            raw = env.get(ENV_PREFIX + env_name(f))
            if raw is not None and raw != "":
                values[f.name] = _convert(f, raw)
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values).validated()

    def validated(self) -> Settings:
        problems = []
        if not 0 <= self.port <= 65535:
            problems.append("port must be 0..65535")
        if self.workers < 0:
            problems.append("workers must be >= 0")
        if not (self.derive_timeout_s > 0 and self.builtin_derive_timeout_s > 0 and self.check_timeout_s > 0):
            problems.append("timeouts must be > 0 s")
        for name in ("max_bodies", "max_coordinates", "max_parameters", "max_expression_length",
                     "max_expression_nodes", "max_body_bytes"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be >= 1")
        if not self.max_answer_mb >= 0:
            problems.append("max answer must be >= 0 MB (0: no limit)")
        if self.root_path and not self.root_path.startswith("/"):
            problems.append("root path must start with '/'")
        if problems:
            raise ValueError("invalid settings: " + "; ".join(problems))
        return dataclasses.replace(self, root_path=self.root_path.rstrip("/"))

    # ---- derived values ---------------------------------------------------------------------
    def data_path(self) -> Path:
        """The data dir: ``data_dir``, else ``$LAGRANGELAB_DATA_DIR`` (also for settings made in
        code), else :data:`DEFAULT_DATA_DIR` in the working directory; absolute."""
        chosen = self.data_dir or os.environ.get(ENV_PREFIX + "DATA_DIR") or DEFAULT_DATA_DIR
        return Path(chosen).expanduser().resolve()

    def jit_cache_path(self) -> Path | None:
        """The compiled-loop cache: ``jit_cache_dir``, else ``$LAGRANGELAB_JIT_CACHE_DIR`` (also
        for settings made in code), else the user's cache folder; None when it is ``off``."""
        chosen = self.jit_cache_dir or os.environ.get(ENV_PREFIX + "JIT_CACHE_DIR") or ""
        if chosen.strip().lower() in ("off", "none", "0"):
            return None
        return Path(chosen).expanduser().resolve() if chosen else default_cache_dir()

    def max_answer_bytes(self) -> int | None:
        """The limit on one full derivation answer in bytes (1 MB = 10**6 bytes); None for none."""
        return int(self.max_answer_mb * 1e6) if self.max_answer_mb > 0 else None

    def model_limits(self) -> ModelLimits:
        """The limits a posted model is validated against."""
        expr = dataclasses.replace(
            ExpressionLimits(), max_length=self.max_expression_length, max_nodes=self.max_expression_nodes
        )
        return dataclasses.replace(
            ModelLimits(), max_bodies=self.max_bodies, max_coordinates=self.max_coordinates,
            max_parameters=self.max_parameters, expression=expr,
        )


def env_name(f: dataclasses.Field) -> str:
    """The part after ``LAGRANGELAB_`` (``derive_timeout_s`` is ``DERIVE_TIMEOUT``)."""
    return f.metadata.get("env", f.name.upper())


def _convert(f: dataclasses.Field, raw: str) -> Any:
    kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    try:
        if kind == "bool":
            low = raw.strip().lower()
            if low not in {"1", "0", "true", "false", "yes", "no", "on", "off"}:
                raise ValueError(raw)
            return low in {"1", "true", "yes", "on"}
        if kind == "int":
            return int(raw)
        if kind == "float":
            return float(raw)
        if kind.startswith("tuple"):
            return tuple(p.strip() for p in raw.split(",") if p.strip())
        return raw
    except ValueError:
        raise ValueError(f"{ENV_PREFIX}{env_name(f)}={raw!r} is not a valid {kind}") from None


@cache
def get_settings() -> Settings:
    """The settings of this process's environment, read once (``get_settings.cache_clear()``
    reads them again). Only what is built without settings uses them: the CLI makes its own
    (flags over the environment) and hands them to ``create_app``, which keeps them on the app."""
    return Settings.from_env()
