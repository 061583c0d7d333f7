"""A job's answer sent from its worker to the server, the large bytes beside the pickle.

A derivation's answer is its JSON text and its pickled derivation: a UR5 with symbolic
parameters, 31 MB and 10 MB. Pickled whole and sent down the worker's pipe, those bytes were
copied four times (into the pickle, through the socket in 200 kB pieces both ways, out of the
pickle): 0.1-0.4 s of a 2 s request, most of it the pipe. Here, a result's bytes of
:data:`OUT_OF_BAND_BYTES` or more are pickled out of band (pickle protocol 5,
:class:`pickle.PickleBuffer`) and written once into an anonymous file (``memfd_create``), whose
descriptor goes over the pipe (``SCM_RIGHTS``, :func:`multiprocessing.reduction.send_handle`)
ahead of the small pickle; the server reads each buffer once from the file. Where there are no
anonymous files or descriptors to pass, the result is pickled whole, as before.

On the pipe, a result sent so is ``("out_of_band", [size, ...])``, then the descriptor, then the
pickle (:func:`send`); :func:`receive` reads the rest after that first message. No web imports here.
"""

from __future__ import annotations

import os
import pickle
import socket
import tempfile
from collections.abc import Sequence
from typing import Any

__all__ = ["OUT_OF_BAND_BYTES", "anonymous_file", "dumps", "receive", "send"]

#: the size from which a result's bytes travel beside its pickle
OUT_OF_BAND_BYTES = 1 << 20
#: whether this system passes descriptors between processes (Unix sockets' SCM_RIGHTS)
_PASSES_DESCRIPTORS = hasattr(socket, "AF_UNIX") and hasattr(socket, "CMSG_LEN")


def dumps(message: tuple) -> tuple[bytes, list[pickle.PickleBuffer]]:
    """``message`` pickled, the large bytes items of a tuple result (its last item) left out as
    buffers (none where descriptors cannot be passed)."""
    buffers: list[pickle.PickleBuffer] = []
    if not _PASSES_DESCRIPTORS or not isinstance(message[-1], tuple):
        return pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL), buffers
    result = tuple(pickle.PickleBuffer(x) if isinstance(x, bytes) and len(x) >= OUT_OF_BAND_BYTES else x
                   for x in message[-1])
    payload = pickle.dumps((*message[:-1], result), protocol=5, buffer_callback=buffers.append)
    return payload, buffers


def send(conn: Any, payload: bytes, buffers: Sequence[pickle.PickleBuffer]) -> None:
    """Send what :func:`dumps` made over ``conn`` (a ``multiprocessing`` connection on a Unix
    socket): the buffers, if any, in one anonymous file ahead of the pickle."""
    if buffers:
        from multiprocessing import reduction

        try:
            fd = anonymous_file("lagrangelab-result", buffers)
        except OSError:  # (no file to be had: the buffers go inside the pickle after all)
            conn.send_bytes(pickle.dumps(pickle.loads(payload, buffers=buffers), protocol=pickle.HIGHEST_PROTOCOL))
            return
        try:
            conn.send_bytes(pickle.dumps(("out_of_band", [b.raw().nbytes for b in buffers])))
            reduction.send_handle(conn, fd, 0)  # (the process id is Windows's)
        finally:
            os.close(fd)
    conn.send_bytes(payload)


def receive(conn: Any, sizes: list[int]) -> Any:
    """The message sent after ``("out_of_band", sizes)`` on ``conn``: the descriptor's buffers
    read, then the pickle loaded with them. ``EOFError`` when the sender is gone."""
    from multiprocessing import reduction

    try:
        fd = reduction.recv_handle(conn)
    except (RuntimeError, OSError) as exc:  # (no descriptor came: the worker died sending it)
        raise EOFError(str(exc)) from exc
    with os.fdopen(fd, "rb") as f:  # (as the step printer reads its files: buffered reads of n bytes each)
        f.seek(0)  # (the descriptor shares the worker's offset, at the file's end)
        buffers = [f.read(n) for n in sizes]
    if any(len(b) != n for b, n in zip(buffers, sizes, strict=True)):
        raise EOFError("the worker's result file is short")
    return pickle.loads(conn.recv_bytes(), buffers=buffers)


def anonymous_file(name: str, buffers: Sequence[Any]) -> int:
    """A descriptor of an anonymous file holding ``buffers`` one after the other (nothing is left
    on disk when every process holding it has closed it)."""
    fd = os.memfd_create(name) if hasattr(os, "memfd_create") else _unlinked_file(name)
    try:
        for buffer in buffers:
            view = memoryview(buffer).cast("B")
            while view:
                view = view[os.write(fd, view):]
    except BaseException:
        os.close(fd)
        raise
    return fd


def _unlinked_file(name: str) -> int:
    fd, path = tempfile.mkstemp(prefix=name + "-")
    os.unlink(path)
    return fd
