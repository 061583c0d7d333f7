"""The live 3D scenes (viser): one scene per model, one session (state, GUI, thread) per tab.

The scene imports the core and the service, never the HTTP layer; the API's ``routes/scene.py``
serves the viser client and relays its websocket through the app's own port.
"""

from lagrangelab.scene.hub import SCENE_PREFIX, SceneCatalog, SceneHost, SceneHub, create_session
from lagrangelab.scene.motion import DifferentialDriveMotion, MechanismMotion, MobileRobotMotion

__all__ = [
    "SCENE_PREFIX",
    "SceneCatalog",
    "SceneHost",
    "SceneHub",
    "create_session",
    "MechanismMotion",
    "MobileRobotMotion",
    "DifferentialDriveMotion",
]
