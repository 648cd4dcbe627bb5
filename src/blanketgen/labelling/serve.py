"""``blanketgen annotate serve``: the correction page over HTTP, on 127.0.0.1 only.

The page (labelling/page/: HTML, JS, CSS) asks for a frame's image and keypoints and posts
each drag, toggle and undo as json; every post is written to the store before the answer
goes back, so what the page shows as saved is on disk. Requests naming another host are
refused (a web page elsewhere cannot reach the server through a name that resolves to
127.0.0.1), and posts must be json (a plain form from another site cannot send one)."""

from __future__ import annotations

import errno
import json
import logging
import re
import signal
import threading
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from blanketgen.labelling.correct import LOW_CONFIDENCE, Correction, CorrectionError
from blanketgen.labelling.recording import Recording
from blanketgen.labelling.store import AnnotationStore

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
PAGE = {
    "/": ("index.html", "text/html"),
    "/page.js": ("page.js", "text/javascript"),
    "/page.css": ("page.css", "text/css"),
}
MAX_BODY = 4096  # bytes: the largest post is one joint's move


class ServeError(ValueError):
    """The server cannot start: the message names the file or the port."""


def open_recording(store: AnnotationStore, path: Path | None) -> Recording:
    """The annotation's recording: ``path``, else the one its meta names (relative to the
    annotation file's folder when not found as given); its size and frame count must match."""
    if path is None:
        named = Path(str(store.meta["recording"]))
        path = named if named.exists() or named.is_absolute() else store.path.parent / named
    rec = Recording.open(path)
    meta = store.meta
    if rec.size != (meta["width"], meta["height"]):
        raise ServeError(
            f"{path}: {rec.size[0]}x{rec.size[1]} px, but {store.path} annotates a {meta['width']}x{meta['height']}"
            " recording; pass the right one with --recording"
        )
    if len(rec) != store.frames:
        raise ServeError(
            f"{path}: {len(rec)} frames, but {store.path} annotates {store.frames}; pass the right one with --recording"
        )
    return rec


class CorrectionServer(ThreadingHTTPServer):
    """The HTTP server of one Correction, bound to 127.0.0.1."""

    daemon_threads = True

    def __init__(self, correction: Correction, port: int) -> None:
        self.correction = correction
        try:
            super().__init__((HOST, port), _Handler)
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                raise ServeError(
                    f"port {port} on {HOST} is in use (another annotate serve?): choose another with --port,"
                    " or --port 0 for any free one"
                ) from None
            raise ServeError(f"cannot listen on {HOST}:{port}: {e.strerror}") from None
        self.url = f"http://{HOST}:{self.server_address[1]}/"
        self.hosts = {f"{HOST}:{self.server_address[1]}", f"localhost:{self.server_address[1]}"}


def serve(
    ann: Path,
    recording: Path | None = None,
    port: int = DEFAULT_PORT,
    threshold: float = LOW_CONFIDENCE,
    started: Callable[[str], None] = print,
) -> dict[str, int]:
    """Serve the correction page of ``ann`` until interrupted (Ctrl-C, SIGINT); ``started`` gets
    the URL. -> the progress then (AnnotationStore.progress).

    SIGINT stops it however it was started: a process launched in the background by a
    non-interactive shell inherits SIGINT ignored, and Python then raises no KeyboardInterrupt;
    while it serves, Python's own handler is set (and the one before restored after)."""
    store = AnnotationStore.open(ann)
    try:
        with open_recording(store, recording) as rec:
            server = CorrectionServer(Correction(store, rec, threshold), port)
            with server:
                started(server.url)
                previous = _interruptible()
                try:
                    server.serve_forever()
                except KeyboardInterrupt:
                    pass
                finally:
                    if previous is not None:
                        signal.signal(signal.SIGINT, previous)
            return store.progress()
    finally:
        store.close()


def _interruptible() -> Any:
    """Set Python's SIGINT handler (KeyboardInterrupt) -> the handler before it, or None where
    none can be set or restored (off the main thread; a handler installed outside Python)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    if previous is None:  # not set from Python: it cannot be put back, so leave Python's
        return None
    return previous


_FRAME_IMAGE = re.compile(r"^/image/(\d+)\.jpg$")


class _Handler(BaseHTTPRequestHandler):
    server: CorrectionServer

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("%s " + format, self.address_string(), *args)

    def _send(self, status: int, body: bytes, kind: str, cache: bool = False) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "max-age=3600" if cache else "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, doc: object, status: int = HTTPStatus.OK) -> None:
        self._send(status, json.dumps(doc).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json({"error": message}, status)

    def _host_ok(self) -> bool:
        if self.headers.get("Host", "") in self.server.hosts:
            return True
        self._error(HTTPStatus.FORBIDDEN, f"this server answers only {self.server.url}")
        return False

    def do_GET(self) -> None:
        if not self._host_ok():
            return
        url = urlsplit(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        c = self.server.correction
        try:
            if url.path in PAGE:
                name, kind = PAGE[url.path]
                body = resources.files("blanketgen.labelling").joinpath("page", name).read_bytes()
                self._send(HTTPStatus.OK, body, f"{kind}; charset=utf-8")
            elif m := _FRAME_IMAGE.match(url.path):
                self._send(HTTPStatus.OK, c.image(int(m.group(1))), "image/jpeg", cache=True)
            elif url.path == "/api/info":
                self._json(c.info())
            elif url.path == "/api/frame":
                self._json(c.frame(int(query["i"])))
            elif url.path == "/api/low":
                self._json({"frame": c.next_low(int(query["from"]), int(query.get("step", 1)))})
            else:
                self._error(HTTPStatus.NOT_FOUND, f"no {url.path} here")
        except (KeyError, ValueError) as e:
            self._bad(e)

    def do_POST(self) -> None:
        if not self._host_ok():
            return
        if self.headers.get("Content-Type", "").split(";")[0].strip() != "application/json":
            self._error(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "posts are application/json")
            return
        length = int(self.headers.get("Content-Length") or 0)
        if length > MAX_BODY:
            self._error(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"a post is at most {MAX_BODY} bytes")
            return
        c = self.server.correction
        try:
            body = json.loads(self.rfile.read(length) or b"{}")
            path = urlsplit(self.path).path
            if path == "/api/show":
                self._json(c.show(int(body["frame"])))
            elif path == "/api/move":
                self._json(c.move(int(body["frame"]), int(body["joint"]), float(body["x"]), float(body["y"])))
            elif path == "/api/hidden":
                self._json(c.set_hidden(int(body["frame"]), int(body["joint"]), bool(body["hidden"])))
            elif path == "/api/undo":
                self._json(c.undo())
            else:
                self._error(HTTPStatus.NOT_FOUND, f"no {path} here")
        except (KeyError, ValueError, TypeError) as e:
            self._bad(e)

    def _bad(self, e: Exception) -> None:
        """A request the page should not have sent, or one the annotation refuses: 400 with why."""
        if isinstance(e, CorrectionError):
            message = str(e)
        elif isinstance(e, KeyError):
            message = f"missing {e.args[0]!r}"
        else:
            message = f"bad request: {e}"
        log.warning("%s: %s", self.path, message)
        self._error(HTTPStatus.BAD_REQUEST, message)
