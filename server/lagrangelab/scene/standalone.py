"""Run one model's scene on a plain viser server, without the web app (the examples use this)."""

from __future__ import annotations

import argparse
import time

import viser

from lagrangelab.app.composition import build_service
from lagrangelab.scene.hub import SceneCatalog, SceneHub

__all__ = ["run_scene"]


def run_scene(model_id: str, port: int = 8080, seconds: float | None = None) -> None:
    """Serve ``model_id`` at http://127.0.0.1:<port>/ (each tab its own session) until Ctrl-C.

    ``seconds`` stops the server after that long (for smoke tests). viser moves to the next free
    port if ``port`` is taken; the URL printed is the one to open. The scene's service comes
    from :func:`~lagrangelab.app.composition.build_service`, as the app's does.
    """
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    server.gui.configure_theme(show_share_button=False)
    hub = SceneHub(server, SceneCatalog(build_service()), fixed_model=model_id)
    print(f"{model_id}: open http://127.0.0.1:{server.get_port()}/  (Ctrl-C to stop)")
    start = time.monotonic()
    try:
        while seconds is None or time.monotonic() - start < seconds:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        hub.close()
        server.stop()


def main_for(model_id: str) -> None:
    """Command line of an example script: ``--port`` and ``--seconds``."""
    parser = argparse.ArgumentParser(description=f"The {model_id} scene on a local viser server.")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--seconds", type=float, default=None, help="stop after this many seconds")
    args = parser.parse_args()
    run_scene(model_id, args.port, args.seconds)
