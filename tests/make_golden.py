"""Record the API's answers for every built-in model (run once against the code before a
restructure; tests/test_golden.py compares the current answers with them).

    python tests/make_golden.py      # writes tests/golden/<model>.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from fastapi.testclient import TestClient

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from golden_requests import requests_for, strip  # noqa: E402
from lagrangelab.api.app import create_app  # noqa: E402


def main() -> None:
    with TestClient(create_app()) as client:
        for mid in [m["id"] for m in client.get("/api/models").json()]:
            out = {}
            for name, (path, body) in requests_for(mid).items():
                r = client.post(path, json=body) if body is not None else client.get(path)
                out[name] = {"status": r.status_code, "body": strip(r.json())}
            (HERE / "golden" / f"{mid}.json").write_text(json.dumps(out, indent=0, sort_keys=True) + "\n")
            print(mid, len(json.dumps(out)) // 1024, "KiB")


if __name__ == "__main__":
    main()
