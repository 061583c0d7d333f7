"""A job's large bytes go from the worker to the server beside its pickle, in an anonymous file
whose descriptor crosses the pipe (``app/result_transfer.py``); small results, and results that
are no tuple, are pickled whole. Checked on a real pipe between two ends, and through a worker
pool (a real worker process), with the bytes compared in full."""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import threading

import pytest

from lagrangelab.app import result_transfer
from lagrangelab.app.workers import WorkerPool

BIG = result_transfer.OUT_OF_BAND_BYTES


def _through_a_pipe(message: tuple) -> tuple[tuple, object]:
    """``message`` sent as a worker sends its answer and read as the server reads it: (what
    arrived, the first thing the pipe carried)."""
    server, worker = mp.Pipe(duplex=True)
    sender = threading.Thread(target=lambda: result_transfer.send(worker, *result_transfer.dumps(message)))
    sender.start()
    first = pickle.loads(server.recv_bytes())
    got = result_transfer.receive(server, first[1]) if first[0] == "out_of_band" else first
    sender.join()
    server.close()
    worker.close()
    return got, first


def test_large_bytes_of_a_result_travel_in_a_file_and_arrive_whole() -> None:
    answer, blob = os.urandom(BIG + 17), os.urandom(3 * BIG)
    got, first = _through_a_pipe(("ok", (answer, blob, {"pickled": 1}, b"small")))
    assert first == ("out_of_band", [len(answer), len(blob)])
    assert got == ("ok", (answer, blob, {"pickled": 1}, b"small"))
    assert type(got[1][0]) is bytes


@pytest.mark.parametrize("message", [("ok", (b"x" * 10, {"a": 1})), ("ok", b"y" * (BIG + 1)), ("model_error", "timeout", "t", "m")])
def test_small_results_and_others_are_one_pickle(message: tuple) -> None:
    got, first = _through_a_pipe(message)
    assert first == got == message


def big_result_job(send, n: int) -> tuple[bytes, bytes, int]:
    """A result with two large byte strings (deterministic, so the caller can rebuild them)."""
    return bytes(range(256)) * (n // 256), b"\x00\xff" * (n // 2), n


def test_a_worker_sends_its_large_result_beside_the_pickle() -> None:
    pool = WorkerPool(size=1, timeout_s=120, memory_mb=1024)
    try:
        n = 4 * BIG
        a, b, k = pool.run(big_result_job, (n,))
        assert (a, b, k) == big_result_job(None, n)
        assert pool.run(big_result_job, (256,)) == big_result_job(None, 256)  # (the worker is still in step)
    finally:
        pool.close()
