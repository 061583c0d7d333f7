"""Static files with content-hashed URLs and long-lived cache headers.

:func:`asset_version` is a hash of every file under ``web/`` (their paths and bytes), computed
once per process. The pages reference their assets by URLs that carry it:

* ``/static/v/<version>/js/lesson.js`` for the module scripts, so that the modules they import
  (``./math.js``) resolve under the same versioned folder;
* ``/static/css/site.css?v=<version>`` for style sheets and vendored scripts, so that the fonts a
  style sheet names relatively keep their plain ``/static/vendor/katex/fonts/…`` URLs.

A URL with the current version is answered with ``Cache-Control: public, max-age=31536000,
immutable`` (its content cannot change while the version stays); every other ``/static/…`` URL,
including an old version's, is answered with ``no-cache`` and the ETag StaticFiles already sends,
so a browser revalidates it. The un-hashed URLs keep working.

A page's module script comes, by default, as one bundled module made from its whole module
graph (``api/module_bundle.py``) at ``/static/v/<version>/js/lesson.bundle-<hash>.js``, where
``<hash>`` is that bundle's own (:func:`bundle_url`; made once per process and script, the first
time a page names it, and kept in memory as a file is; a bundle URL of any other hash is a 404).

A file asked for by a current-version URL is read once and kept in memory with its gzip made
once (:class:`AssetMemory`): its content cannot change while the version stays, and a lesson
page asks for twenty such files at once, each of which cost 7-10 ms through ``StaticFiles``
(a file lookup and a read in worker threads, a level-1 gzip per request) on the shared box.
"""

from __future__ import annotations

import gzip
import hashlib
import posixpath
import re
import stat
import threading
from dataclasses import dataclass
from email.utils import formatdate
from functools import cache
from mimetypes import guess_type
from pathlib import Path
from urllib.parse import parse_qs

import anyio.to_thread
from starlette.datastructures import Headers
from starlette.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

from lagrangelab.api.compression import GZIP_MIN_BYTES
from lagrangelab.api.module_bundle import BundleError, bundle
from lagrangelab.app.resources import web_dir

__all__ = ["IMMUTABLE", "AssetMemory", "VersionedStatic", "asset_version", "bundle_url", "versioned"]

IMMUTABLE = "public, max-age=31536000, immutable"
REVALIDATE = "no-cache"


@cache
def asset_version(folder: Path | None = None) -> str:
    """12 hex digits of the SHA-256 of every file under ``folder`` (``web/``): path and content."""
    root = folder if folder is not None else web_dir()
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def versioned(root: str, path: str, *, folder: bool = False) -> str:
    """The hashed URL of ``/static/<path>`` under the page's ``root``: in a versioned folder
    (``folder``: module scripts) or with a ``?v=`` query."""
    if folder:
        return f"{root}/static/v/{asset_version()}/{path}"
    return f"{root}/static/{path}?v={asset_version()}"


#: media types worth gzipping (fonts and raster images are compressed already)
_COMPRESSIBLE = ("text/", "image/svg+xml", "application/json", "application/javascript")


@dataclass(frozen=True)
class _Asset:
    body: bytes
    gzipped: bytes | None  #: made once (level 9), when the type compresses and the body is 1 kB or more
    media_type: str
    etag: str
    last_modified: str

    def response(self, scope: Scope, static: StaticFiles) -> Response:
        """The asset's answer to ``scope``: a 304 to a conditional GET it satisfies (the ETag, or
        not changed since the date: the rules of ``static``'s own responses), else its body."""
        headers = {"cache-control": IMMUTABLE, "etag": self.etag, "last-modified": self.last_modified}
        if self.gzipped is not None:
            headers["vary"] = "Accept-Encoding"
        request = Headers(scope=scope)
        if static.is_not_modified(Headers(headers), request):
            return Response(status_code=304, headers=headers)
        if self.gzipped is not None and "gzip" in request.get("accept-encoding", ""):
            headers["content-encoding"] = "gzip"  # (QuickCompression passes it on as it is)
            return Response(self.gzipped, media_type=self.media_type, headers=headers)
        return Response(self.body, media_type=self.media_type, headers=headers)


def _load(full_path: str) -> _Asset:
    path = Path(full_path)
    return _asset(path.read_bytes(), guess_type(full_path)[0] or "text/plain", path.stat().st_mtime)


def _asset(body: bytes, media_type: str, mtime: float) -> _Asset:
    squeeze = len(body) >= GZIP_MIN_BYTES and media_type.startswith(_COMPRESSIBLE)
    return _Asset(body, gzip.compress(body, compresslevel=9, mtime=0) if squeeze else None, media_type,
                  f'"{hashlib.sha256(body).hexdigest()[:16]}"', formatdate(mtime, usegmt=True))


_BUNDLE_PATH = re.compile(r"^js/([\w-]+)\.bundle-[0-9a-f]{12}\.js$")
_bundles: dict[tuple[str, str], tuple[str, _Asset]] = {}
_bundles_lock = threading.Lock()


def _bundle(script: str) -> tuple[str, _Asset]:
    """The bundle of ``web/js/<script>``'s module graph: its path under the versioned folder (with
    its own hash) and its asset, made once per process (and ``web/`` version) under a lock."""
    key = (script, asset_version())
    made = _bundles.get(key)
    if made is None:
        with _bundles_lock:
            made = _bundles.get(key)
            if made is None:
                folder = web_dir() / "js"
                body = bundle(folder, script).encode()
                newest = max(p.stat().st_mtime for p in folder.glob("*.js"))
                path = f"js/{script.removesuffix('.js')}.bundle-{hashlib.sha256(body).hexdigest()[:12]}.js"
                made = _bundles[key] = (path, _asset(body, "text/javascript", newest))
    return made


def bundle_url(root: str, script: str) -> str:
    """The hashed URL of the one module that holds ``web/js/<script>`` and every module it imports."""
    return f"{root}/static/v/{asset_version()}/{_bundle(script)[0]}"


def _bundle_at(path: str) -> _Asset | None:
    """The bundle whose path is ``path`` (``js/lesson.bundle-<hash>.js``), or None: no such
    script, not bundled, or another hash."""
    match = _BUNDLE_PATH.match(path)
    if not match or not (web_dir() / "js" / f"{match.group(1)}.js").is_file():
        return None
    try:
        made_path, asset = _bundle(f"{match.group(1)}.js")
    except BundleError:
        return None
    return asset if made_path == path else None


class AssetMemory:
    """The files of ``web/`` asked for by current-version URLs, each read (and gzipped) once.

    Only a file that exists is kept, under its normalised path, so the memory holds at most
    ``web/`` itself (3 MB); a path that is not normalised (``js/./x.js``) is not kept."""

    def __init__(self) -> None:
        self._assets: dict[str, _Asset] = {}

    async def get(self, static: StaticFiles, path: str) -> _Asset | None:
        """The asset at ``path`` (relative to the static folder), or None if it is no file."""
        asset = self._assets.get(path)
        if asset is not None or posixpath.normpath(path) != path or path.startswith(("/", ".")):
            return asset
        try:
            full_path, found = await anyio.to_thread.run_sync(static.lookup_path, path)
        except (OSError, ValueError):
            return None  # StaticFiles answers it (a 404, or a 401 for a file it may not read)
        if found is None or not stat.S_ISREG(found.st_mode):
            return None
        asset = self._assets[path] = await anyio.to_thread.run_sync(_load, full_path)
        return asset


class VersionedStatic(StaticFiles):
    """``web/`` as static files with cache headers by version. With ``prefixed`` (mounted at
    ``/static/v``) the first path segment is the version and the rest the file; otherwise the
    version is the ``v`` query parameter, if any. A current-version file is answered from
    :class:`AssetMemory`."""

    def __init__(self, *, prefixed: bool = False, **kwargs) -> None:
        super().__init__(**kwargs)
        self.prefixed = prefixed
        self.memory = AssetMemory()

    async def get_response(self, path: str, scope: Scope) -> Response:
        if self.prefixed:
            version, _, path = path.replace("\\", "/").partition("/")
        else:
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            version = (query.get("v") or [""])[0]
        if version == asset_version() and scope["method"] in ("GET", "HEAD"):
            asset = _bundle_at(path) if self.prefixed and ".bundle-" in path else await self.memory.get(self, path)
            if asset is not None:
                return asset.response(scope, self)
        response = await super().get_response(path, scope)
        if response.status_code in (200, 304):
            response.headers["cache-control"] = IMMUTABLE if version == asset_version() else REVALIDATE
        return response
