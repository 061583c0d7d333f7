"""The answers made per request come zstd-compressed to a client that takes zstd, gzipped to one
that takes only gzip, as they are to one that takes neither (api/compression.py: QuickCompression).

The reference for the bytes is the answer sent as it is (``Accept-Encoding: identity``): the zstd
and the gzip bodies, unpacked independently (``zstandard``, ``gzip``), must be those bytes.
"""

from __future__ import annotations

import gzip
from concurrent.futures import ThreadPoolExecutor

import anyio
import pytest
import zstandard

from lagrangelab.api.compression import GZIP_MIN_BYTES, QuickCompression, accepts_zstd

SIMULATION = {"model": "pendulum", "q0": [0.5], "qdot0": [0.0], "t_final": 5.0, "dt": 0.01, "samples": 800}
CHROMIUM = "gzip, deflate, br, zstd"


def _raw(client, accept: str, path: str = "/api/simulate", body: dict | None = None):
    """(status, headers, the body as sent, not unpacked)."""
    with client.stream("POST", path, json=body or SIMULATION, headers={"Accept-Encoding": accept}) as r:
        return r.status_code, r.headers, b"".join(r.iter_raw())


@pytest.mark.parametrize("accept", [CHROMIUM, "zstd", "ZSTD;q=0.5, gzip"])
def test_a_simulation_comes_zstd_compressed_to_a_client_that_takes_it(client, accept) -> None:
    status, plain_headers, plain = _raw(client, "identity")
    assert status == 200 and "content-encoding" not in plain_headers and len(plain) > GZIP_MIN_BYTES
    status, headers, packed = _raw(client, accept)
    assert status == 200 and headers["content-encoding"] == "zstd" and headers["vary"] == "Accept-Encoding"
    assert int(headers["content-length"]) == len(packed) < len(plain)
    assert zstandard.ZstdDecompressor().decompress(packed) == plain
    assert headers["content-type"] == plain_headers["content-type"] == "application/json"
    assert "default-src 'self'" in headers["content-security-policy"]


@pytest.mark.parametrize("accept", ["gzip", "gzip, deflate", "zstd;q=0, gzip", "zstd;q=0.0, gzip"])
def test_a_client_that_does_not_take_zstd_gets_gzip(client, accept) -> None:
    _, _, plain = _raw(client, "identity")
    status, headers, packed = _raw(client, accept)
    assert status == 200 and headers["content-encoding"] == "gzip" and headers["vary"] == "Accept-Encoding"
    assert gzip.decompress(packed) == plain


def test_small_answers_are_sent_as_they_are(client) -> None:
    health = client.get("/api/health", headers={"Accept-Encoding": CHROMIUM})
    assert health.status_code == 200 and "content-encoding" not in health.headers  # (under GZIP_MIN_BYTES)


def test_cached_derivations_and_pages_are_zstd_once_for_a_client_that_takes_it(client) -> None:
    """A client naming zstd gets a cached derivation and a page zstd'ed, compressed once for
    all its requests (api/compression.py: ZstdOnce), unpacked to the very bytes sent plain; one
    naming only gzip (or refusing zstd) still gets them gzipped once."""
    zstd_once = client.app.state.zstd_once
    for path, body in (("/api/derive", {"model": "two_link_arm"}), ("/lessons/acrobot", None)):
        method = "POST" if body else "GET"
        plain = client.request(method, path, json=body, headers={"Accept-Encoding": "identity"}).content
        before = zstd_once.compressions
        for _ in range(3):
            with client.stream(method, path, json=body, headers={"Accept-Encoding": CHROMIUM}) as r:
                packed = b"".join(r.iter_raw())
            assert r.headers["content-encoding"] == "zstd" and r.headers["vary"] == "Accept-Encoding", path
            assert zstandard.ZstdDecompressor().decompress(packed) == plain, path
        assert zstd_once.compressions - before <= 1, path
        with client.stream(method, path, json=body, headers={"Accept-Encoding": "gzip, zstd;q=0"}) as r:
            packed = b"".join(r.iter_raw())
        assert r.headers["content-encoding"] == "gzip" and gzip.decompress(packed) == plain, path


def test_the_weight_of_zstd_is_read() -> None:
    def scope(value: bytes) -> dict:
        return {"headers": [(b"accept-encoding", value)]}

    assert accepts_zstd(scope(b"gzip, zstd"))
    assert accepts_zstd(scope(b"zstd;q=0.001"))
    assert not accepts_zstd(scope(b"zstd;q=0"))
    assert not accepts_zstd(scope(b"zstd;q=nonsense"))
    assert not accepts_zstd(scope(b"gzip, br"))
    assert not accepts_zstd({"headers": []})


@pytest.mark.parametrize("chunks", [[b"x" * 3000], [b'{"a": 1, ' * 400, b'"b": 2, ' * 400, b"}"],
                                    [bytes(range(256)) * 600]])  # (one body; a stream; 150 kB: a worker thread)
def test_streams_and_large_bodies_unpack_to_what_was_sent(chunks) -> None:
    async def app(scope, receive, send):
        headers = [(b"content-type", b"text/plain")]
        if len(chunks) == 1:
            headers.append((b"content-length", str(len(chunks[0])).encode()))
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        for i, chunk in enumerate(chunks):
            await send({"type": "http.response.body", "body": chunk, "more_body": i < len(chunks) - 1})

    sent: list[dict] = []

    async def send(message):
        sent.append(message)

    async def receive():
        return {"type": "http.request", "body": b""}

    scope = {"type": "http", "headers": [(b"accept-encoding", b"zstd")]}
    with ThreadPoolExecutor(1) as pool:  # (anyio.run in a thread: the suite may run an event loop in this one)
        pool.submit(anyio.run, QuickCompression(app), scope, receive, send).result()
    start, *bodies = sent
    headers = dict(start["headers"])
    assert headers[b"content-encoding"] == b"zstd"
    packed = b"".join(m.get("body", b"") for m in bodies)
    reader = zstandard.ZstdDecompressor().decompressobj()
    assert reader.decompress(packed) == b"".join(chunks)
    if len(chunks) == 1:
        assert int(headers[b"content-length"]) == len(packed)
    else:
        assert b"content-length" not in headers



def test_a_cached_derivation_is_compressed_off_the_event_loop(client, monkeypatch) -> None:
    """A derivation cached and sent plain, then asked for by a zstd client and a gzip client:
    each first compression runs in a worker thread, never on the event loop (a 4.6 MB answer
    takes 12-37 ms to compress: every other request would wait for it); the bodies unpack to
    the plain bytes."""
    import asyncio

    from lagrangelab.api.compression import GzipOnce

    on_loop: list[bool] = []
    real = GzipOnce.__call__

    def recorded(self, body: bytes) -> bytes:
        if not self.holds(body):
            try:
                asyncio.get_running_loop()
                on_loop.append(True)
            except RuntimeError:
                on_loop.append(False)
        return real(self, body)

    from lagrangelab.core.model.builtin import planar_arm

    monkeypatch.setattr(GzipOnce, "__call__", recorded)
    body = {"model": dict(planar_arm(3), title="compressed off the event loop")}  # (a model no other test derives)
    plain = client.post("/api/derive", json=body, headers={"Accept-Encoding": "identity"}).content
    status, headers, packed = _raw(client, CHROMIUM, "/api/derive", body)
    assert status == 200 and headers["content-encoding"] == "zstd"
    assert zstandard.ZstdDecompressor().decompress(packed) == plain
    status, headers, packed = _raw(client, "gzip", "/api/derive", body)
    assert status == 200 and headers["content-encoding"] == "gzip" and gzip.decompress(packed) == plain
    assert on_loop == [False, False]


def test_a_large_body_compressed_once_by_every_core_unpacks_to_itself() -> None:
    """A body past ``ZSTD_THREADED_BYTES`` (a published arm's answer) is zstd'ed by one thread
    per core: still one frame a client unpacks to the very bytes."""
    import os

    import zstandard

    from lagrangelab.api.compression import ZSTD_THREADED_BYTES, ZstdOnce

    body = (os.urandom(4096).hex().encode() * (ZSTD_THREADED_BYTES // 8192 + 3))
    assert len(body) >= ZSTD_THREADED_BYTES
    once = ZstdOnce()
    packed = once(body)
    assert once(body) is packed and once.compressions == 1
    assert zstandard.ZstdDecompressor().decompress(packed, max_output_size=len(body)) == body
    assert len(packed) < len(body) // 2
