"""Event streams are compressed event by event (issue 22): the workbench's streamed derivation and
the instructor's grid, zstd or gzip as the client takes them, each event flushed whole."""

from __future__ import annotations

import json
import zlib

import pytest
import zstandard
from fastapi.testclient import TestClient

from classroom import new_class, signed_in
from lagrangelab.api.stream_compression import _each, _Gzip, _Zstd
from lagrangelab.core.model.builtin import planar_arm

EVENTS = [": still deriving\n\n", b'event: step\ndata: {"index":1,"x":"' + b"q1*" * 4000 + b'"}\n\n',
          'event: step\ndata: {"index":2}\n\n', b"event: done\ndata: " + json.dumps({"steps": list(range(3000))}).encode() + b"\n\n"]


@pytest.mark.parametrize("squeeze, decoder", [(_Gzip, lambda: zlib.decompressobj(31)),
                                               (_Zstd, lambda: zstandard.ZstdDecompressor().decompressobj())])
def test_each_event_decodes_whole_as_soon_as_it_is_sent(squeeze, decoder) -> None:
    chunks = list(_each(EVENTS, squeeze()))
    assert len(chunks) == len(EVENTS) + 1
    unpack = decoder()
    for event, chunk in zip(EVENTS, chunks):
        assert unpack.decompress(chunk) == (event.encode() if isinstance(event, str) else event)
    assert unpack.decompress(chunks[-1]) == b""
    assert sum(map(len, chunks)) < sum(map(len, EVENTS)) / 3


def _events(text: str) -> list[tuple[str, object]]:
    out = []
    for block in text.split("\n\n"):
        lines = block.strip().split("\n")
        if lines[0].startswith("event: "):
            out.append((lines[0][7:], json.loads(lines[1].removeprefix("data: "))))
    return out


def test_the_streamed_derivation_is_sent_compressed_and_reads_the_same(client: TestClient) -> None:
    model = planar_arm(2) | {"title": "A compressed stream"}
    body = {"model": model, "detail": "outline"}
    plain = client.post("/api/derive?stream=true", json=body, headers={"accept-encoding": "identity"})
    assert plain.status_code == 200 and "content-encoding" not in plain.headers
    expected = _events(plain.text)
    assert [k for k, _ in expected][-1] == "done" and len(expected) > 10
    for encoding in ("zstd", "gzip"):
        with client.stream("POST", "/api/derive?stream=true", json=body, headers={"accept-encoding": encoding}) as r:
            assert r.status_code == 200 and r.headers["content-encoding"] == encoding
            assert r.headers["vary"] == "Accept-Encoding" and r.headers["content-type"].startswith("text/event-stream")
            text = r.read().decode()
            assert r.num_bytes_downloaded < len(text) / 4, (encoding, r.num_bytes_downloaded, len(text))
        assert _events(text) == expected, encoding


def test_the_instructors_grid_events_are_sent_compressed(class_app) -> None:
    code = new_class(class_app)
    prof = signed_in(class_app)
    with prof.stream("GET", f"/api/instructor/classes/{code}/events", headers={"accept-encoding": "gzip"}) as r:
        assert r.status_code == 200 and r.headers["content-encoding"] == "gzip"
        first = ""
        for text in r.iter_text():
            first += text
            if "\n\n" in first:
                break
    kind, grid = _events(first)[0]
    assert kind == "grid" and grid == prof.get(f"/api/instructor/classes/{code}").json()
