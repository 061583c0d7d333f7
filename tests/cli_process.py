"""The ``lagrangelab`` command, each run a process of its own forked from one that has imported it.

``python -m lagrangelab.cli`` imports the engine (sympy, scipy, numba: the settings' limits come
from it), SQLAlchemy and Alembic before it does anything: about 2 s of CPU a command, most of a
class-admin test's time. :class:`CliProcess` pays for those imports once: a single-threaded
process imports the CLI and what its class commands import, then forks a child for each
command. The child is a fresh process as a subprocess would be (its own database connections,
caches, standard input and output, environment), runs ``lagrangelab.cli.main(argv)`` and exits
with its code; what it wrote comes back as a :class:`subprocess.CompletedProcess`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["CliProcess"]

#: the forking process: one JSON request a line in ({argv, env, stdin, stdout, stderr}: paths of
#: files), the child's exit code a line out; a child still running after ``timeout`` s is killed
_FORKER = r"""
import json, os, signal, sys
import lagrangelab.cli as cli
import lagrangelab.classes.service, lagrangelab.classes.database, lagrangelab.classes.schema  # noqa: F401
import alembic.command, alembic.config, alembic.runtime.migration  # noqa: F401
requests, answers = os.fdopen(int(sys.argv[1]), "r"), os.fdopen(int(sys.argv[2]), "w")
for line in requests:
    req = json.loads(line)
    pid = os.fork()
    if pid == 0:
        signal.alarm(int(req["timeout"]))
        code = 1  # (an exception: Python's exit code, its traceback on standard error)
        try:
            requests.close()
            os.environ.update(req["env"])
            for fd, path, mode in ((0, req["stdin"], os.O_RDONLY), (1, req["stdout"], os.O_WRONLY), (2, req["stderr"], os.O_WRONLY)):
                os.dup2(os.open(path, mode), fd)
            sys.stdin, sys.stdout, sys.stderr = open(0, closefd=False), open(1, "w", closefd=False), open(2, "w", closefd=False)
            code = cli.main(req["argv"])
        except SystemExit as exc:  # (argparse's errors and --help)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:
            import traceback
            traceback.print_exc()
        finally:
            sys.stdout.flush(); sys.stderr.flush()
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    answers.write(json.dumps(os.waitstatus_to_exitcode(status)) + "\n")
    answers.flush()
"""


class CliProcess:
    """``run(*args, stdin=..., env=...)`` as ``subprocess.run([python, -m, lagrangelab.cli, *args])``
    would answer it (exit code, standard output and error as text), in ``cwd``."""

    def __init__(self, cwd: Path, timeout: float = 120) -> None:
        self.timeout = timeout
        self.dir = Path(tempfile.mkdtemp(prefix="lagrangelab-cli-"))
        to_child, self._requests = os.pipe()
        self._answers_fd, from_child = os.pipe()
        self.proc = subprocess.Popen([sys.executable, "-c", _FORKER, str(to_child), str(from_child)], cwd=cwd,
                                     pass_fds=(to_child, from_child))
        os.close(to_child)
        os.close(from_child)
        self._send = os.fdopen(self._requests, "w")
        self._answers = os.fdopen(self._answers_fd, "r")

    def run(self, *args: str, stdin: str = "", env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        files = {name: self.dir / name for name in ("stdin", "stdout", "stderr")}
        files["stdin"].write_text(stdin)
        for name in ("stdout", "stderr"):
            files[name].write_text("")
        request: dict[str, Any] = {"argv": list(args), "env": env or {}, "timeout": self.timeout,
                                   **{name: str(path) for name, path in files.items()}}
        self._send.write(json.dumps(request) + "\n")
        self._send.flush()
        answer = self._answers.readline()  # the child is killed after `timeout` s, so this returns
        if not answer:
            raise RuntimeError(f"the CLI's forking process ended (exit code {self.proc.wait(timeout=30)})")
        return subprocess.CompletedProcess(["lagrangelab", *args], json.loads(answer), files["stdout"].read_text(),
                                           files["stderr"].read_text())

    def close(self) -> None:
        self._send.close()  # the forker's loop ends
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=30)
        self._answers.close()
        for path in self.dir.iterdir():
            path.unlink()
        self.dir.rmdir()

    def __enter__(self) -> CliProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
