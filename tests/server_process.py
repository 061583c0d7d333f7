"""``lagrangelab serve`` as a subprocess of the tests (for kill -9, restarts and replicas)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx

from live_server import free_port

__all__ = ["ServerProcess"]


class ServerProcess:
    """One ``lagrangelab serve`` on 127.0.0.1 and a free port; ``start()`` waits for its health."""

    def __init__(self, *args: str, env: dict[str, str] | None = None, log: Path | None = None) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.args = ["--host", "127.0.0.1", "--port", str(self.port), "--workers", "0", "--no-warm-builtins",
                     "--no-log-requests", *args]
        self.env = os.environ | {"PYTHONUNBUFFERED": "1"} | (env or {})
        self.log = log
        self.proc: subprocess.Popen | None = None

    def spawn(self) -> ServerProcess:
        out = open(self.log, "ab") if self.log else subprocess.DEVNULL  # noqa: SIM115 - closed with the process
        self.proc = subprocess.Popen([sys.executable, "-m", "lagrangelab.cli", "serve", *self.args],
                                     env=self.env, stdout=out, stderr=subprocess.STDOUT)
        return self

    def wait(self, timeout_s: float = 60) -> ServerProcess:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                tail = self.log.read_text(errors="replace")[-3000:] if self.log else ""
                raise AssertionError(f"the server exited with {self.proc.returncode}:\n{tail}")
            try:
                if httpx.get(self.base + "/api/health", timeout=2).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise AssertionError("the server did not start")

    def start(self) -> ServerProcess:
        return self.spawn().wait()

    def kill(self) -> None:
        """SIGKILL: no shutdown, no flush, nothing but what is on disk already."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.kill()
