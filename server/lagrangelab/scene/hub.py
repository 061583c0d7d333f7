"""Which scene a tab shows, one session per tab, and the app's single viser server.

- :class:`SceneCatalog`: scene ids, on the service that validates and derives their models.
  Every built-in model id is a scene; a posted model gets the id ``custom-<first 16 hex of its
  content hash>`` (validated first, bounded LRU).
- :func:`create_session`: the session class for a model, by the derivation's structure: the
  scene kind its extensions name (``extensions.scene_kind``) looked up in
  :data:`SCENE_SESSIONS` (a free floating planar body, one with no side slip), else a
  kinematic tree's robot, else the mechanism scene.
- :class:`SceneHub`: on one viser server, builds a session when a tab connects and stops it when
  the tab closes. The app's relay connects to viser on the path ``/scene/<id>``; the hub reads
  that path back from the tab's connection (viser 1.1.1 accepts a websocket on any path), so one
  server serves every model. With ``fixed_model`` every tab shows that model (the examples).
- :class:`SceneHost`: the app's viser server, created on first use on 127.0.0.1 with an
  ephemeral port and stopped with the app (``create_app`` builds it with the app's service).
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from typing import Any

import viser

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_ids
from lagrangelab.core.symbolic.extensions import PlanarBodyExtension, scene_kind
from lagrangelab.scene.geometry import skeleton_of
from lagrangelab.scene.mechanism_scene import MechanismSession
from lagrangelab.scene.mobile_scene import DifferentialDriveSession, MobileRobotSession
from lagrangelab.scene.session import SceneSession
from lagrangelab.scene.tree_scene import TreeSession

__all__ = ["SceneCatalog", "SceneHub", "SceneHost", "create_session", "session_kind", "SCENE_SESSIONS", "SCENE_PREFIX"]

log = logging.getLogger("lagrangelab.scene")

#: URL prefix of the scene pages and of the websocket paths the relay opens on viser
SCENE_PREFIX = "/scene/"

#: scene kind (what an extension's ``scene_kind`` names) -> the session that draws it
SCENE_SESSIONS: dict[str, type[SceneSession]] = {
    PlanarBodyExtension.FREE: MobileRobotSession,
    PlanarBodyExtension.NO_SIDE_SLIP: DifferentialDriveSession,
}


class SceneCatalog:
    """Scene ids: the built-in models and the custom models posted to the app."""

    def __init__(self, svc: ModelService, max_custom: int = 64) -> None:
        self.service = svc
        self.max_custom = max_custom
        self._custom: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def add_custom(self, data: Any) -> str:
        """Validate a model dict and return its scene id (the same model gives the same id)."""
        if not isinstance(data, dict):
            raise ModelError("bad_shape", "'model' must be a model object.", "model")
        key, _ = self.service.load(data)
        scene_id = f"custom-{key[:16]}"
        with self._lock:
            self._custom[scene_id] = data
            self._custom.move_to_end(scene_id)
            while len(self._custom) > self.max_custom:
                self._custom.popitem(last=False)
        return scene_id

    def ids(self) -> list[str]:
        with self._lock:
            return builtin_ids() + list(self._custom)

    def spec(self, scene_id: str) -> Any:
        """What ``service.derive`` takes for this scene: a built-in id or the posted model dict."""
        with self._lock:
            if scene_id in self._custom:
                return self._custom[scene_id]
        if scene_id in builtin_ids():
            return scene_id
        raise ModelError("unknown_model", f"There is no scene '{scene_id}'.", "model_id")


def create_session(target: Any, catalog: SceneCatalog, scene_id: str) -> SceneSession:
    """A new (not yet started) session of the right kind for ``scene_id``, on the catalog's service."""
    spec = catalog.spec(scene_id)
    svc = catalog.service
    d = svc.derive(spec)
    kind = session_kind(d)
    if issubclass(kind, MechanismSession):  # the mechanism and the tree scene draw the skeleton
        return kind(target, spec, scene_id, skeleton_of(d.model), svc=svc)
    return kind(target, spec, scene_id, svc=svc)


def session_kind(d: Any) -> type[SceneSession]:
    """The scene for a derivation, by its structure (never the model's name): the session of
    the scene kind its extensions name (:data:`SCENE_SESSIONS`: a free floating planar body
    gets the mobile-robot scene, one with no side slip the differential drive's), else for a
    kinematic tree (the model has ``links``) the robot scene of its links' geometry, else the
    mechanism scene."""
    kind = scene_kind(d)
    if kind is not None and kind in SCENE_SESSIONS:
        return SCENE_SESSIONS[kind]
    if d.model.tree:
        return TreeSession
    return MechanismSession


def connection_path(server: viser.ViserServer, client_id: int) -> str | None:
    """The websocket path a client connected on (viser 1.1.1 internals, pinned in pyproject)."""
    try:
        conn = server._websock_server._live_connections[client_id]
        request = conn.request
        return None if request is None else str(request.path)
    except (AttributeError, KeyError):
        return None


class SceneHub:
    """Per-tab sessions on one viser server (``sessions`` maps client id → session)."""

    def __init__(self, server: viser.ViserServer, catalog: SceneCatalog, fixed_model: str | None = None) -> None:
        self.server = server
        self.catalog = catalog
        self.fixed_model = fixed_model
        self.sessions: dict[int, SceneSession] = {}
        self._lock = threading.Lock()
        self._closed = False
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    def scene_id_of(self, client: viser.ClientHandle) -> str | None:
        if self.fixed_model is not None:
            return self.fixed_model
        path = connection_path(self.server, client.client_id) or ""
        path = path.split("?", 1)[0].rstrip("/")
        if path.startswith(SCENE_PREFIX):
            return path[len(SCENE_PREFIX):]
        return None

    def _connect(self, client: viser.ClientHandle) -> None:
        scene_id = self.scene_id_of(client)
        try:
            if scene_id is None:
                raise ModelError("unknown_model", "Open a scene as /scene/<model id>/.", "")
            session = create_session(client, self.catalog, scene_id)
        except ModelError as exc:
            client.gui.add_markdown(f"**No scene:** {exc.message}")
            return
        with self._lock:
            if self._closed:
                return
            self.sessions[client.client_id] = session
        session.start()

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.stop()

    def close(self) -> None:
        """Stop every session (their threads end within a frame)."""
        with self._lock:
            self._closed = True
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.stop()


class SceneHost:
    """The app's one viser server (127.0.0.1, ephemeral port), created on first use."""

    def __init__(self, catalog: SceneCatalog) -> None:
        self.catalog = catalog
        self.server: viser.ViserServer | None = None
        self.hub: SceneHub | None = None
        self._lock = threading.Lock()

    def ensure(self) -> viser.ViserServer:
        with self._lock:
            if self.server is None:
                server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
                server.gui.configure_theme(show_share_button=False)
                self.hub = SceneHub(server, self.catalog)
                self.server = server
            return self.server

    @property
    def port(self) -> int:
        return self.ensure().get_port()

    def stop(self) -> None:
        with self._lock:
            server, hub = self.server, self.hub
            self.server = self.hub = None
        if hub is not None:
            hub.close()
        if server is not None:
            server.stop()
