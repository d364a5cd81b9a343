"""The explorer's HTTP server: the standard library's ThreadingHTTPServer, GET and HEAD only.

Routes (an exact whitelist: nothing is ever looked up on disk from a request path)::

    /  /index.html        the page                       (package data, read once at start)
    /static/app.js        its script
    /static/style.css     its style sheet
    /api/params           the parameter table and the mesh description (JSON)
    /api/frame?...        both panes, the error pane, figures, timings, the Gouraud scanline (JSON,
                          images as data: URLs)
    /api/image.png?...&pane=left|right|error     one pane as a PNG

Anything else is 404, other methods 405. Bad parameters get 400 with ``{"error": "one line"}``; a
request superseded by a newer one of its session gets 409. Every response says ``no-store`` for the
API, and a Content-Security-Policy that lets the page load nothing from outside this server.
"""
from __future__ import annotations

import ipaddress
import json
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import urlsplit

from .engine import Explorer, Superseded, frame_json, warm_up
from .params import PARAMS, ParamError, parse_query

CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
       "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")
_ASSETS = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/static/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/static/style.css": ("style.css", "text/css; charset=utf-8"),
}
MAX_URL = 8192


def load_assets() -> dict:
    """{route: (bytes, content type)} of the page's files, read from the package once."""
    folder = resources.files("polyshade.explore").joinpath("static")
    return {route: (folder.joinpath(name).read_bytes(), kind) for route, (name, kind) in _ASSETS.items()}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class ExplorerHandler(BaseHTTPRequestHandler):
    server_version = "polyshade-explore"
    sys_version = ""
    protocol_version = "HTTP/1.1"

    # -- responses ---------------------------------------------------------------------------
    def _send(self, status, body: bytes, content_type: str, *, cache=False, extra=()):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-cache" if cache else "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", CSP)
        self.send_header("Referrer-Policy", "no-referrer")
        for name, value in extra:
            self.send_header(name, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status, data, extra=()):
        body = json.dumps(data, separators=(",", ":"), allow_nan=False).encode("utf-8")
        self._send(status, body, "application/json; charset=utf-8", extra=extra)

    def _error(self, status, message, extra=()):
        self._json(status, {"error": message, "status": int(status)}, extra=extra)

    # -- methods -----------------------------------------------------------------------------
    def do_GET(self):
        try:
            self._route()
        except (BrokenPipeError, ConnectionResetError):
            pass
        except Exception as error:  # a bug: answer 500 with one line, keep the traceback in the log
            self.log_error("internal error on %s: %r", self.path, error)
            if self.server.verbose:
                import traceback

                traceback.print_exc()
            try:
                self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"internal error: {type(error).__name__}: {error}")
            except OSError:
                pass

    do_HEAD = do_GET

    def _not_allowed(self):
        self._error(HTTPStatus.METHOD_NOT_ALLOWED, f"method {self.command} is not allowed; use GET",
                    extra=(("Allow", "GET, HEAD"),))

    do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = do_TRACE = do_CONNECT = _not_allowed

    def _route(self):
        if len(self.path) > MAX_URL:
            return self._error(HTTPStatus.REQUEST_URI_TOO_LONG, f"the URL is longer than {MAX_URL} characters")
        parts = urlsplit(self.path)
        path = parts.path
        asset = self.server.assets.get(path)
        if asset is not None:
            return self._send(HTTPStatus.OK, asset[0], asset[1], cache=True)
        explorer = self.server.explorer
        if path == "/api/params":
            return self._json(HTTPStatus.OK, {"params": [p.describe() for p in PARAMS], "mesh": explorer.describe()})
        if path in ("/api/frame", "/api/image.png"):
            image = path == "/api/image.png"
            try:
                query = parse_query(parts.query, image=image)
                ticket = explorer.coalescer.ticket(query.session)
                result = explorer.frame(query, ticket)
            except ParamError as error:
                return self._error(HTTPStatus.BAD_REQUEST, str(error))
            except Superseded:
                return self._error(HTTPStatus.CONFLICT, "superseded by a newer request of this session")
            if image:
                return self._send(HTTPStatus.OK, result["png"][query.pane], "image/png")
            return self._json(HTTPStatus.OK, frame_json(result))
        if path == "/favicon.ico":
            return self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon", cache=True)
        return self._error(HTTPStatus.NOT_FOUND, "not found: this server serves only its page and its renders")

    def log_message(self, format, *args):
        if self.server.verbose:
            sys.stderr.write(f"polyshade explore: {self.address_string()} {format % args}\n")

    def log_error(self, format, *args):
        sys.stderr.write(f"polyshade explore: {format % args}\n")


class ExplorerServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = False  # a port in use is an error, not shared

    def __init__(self, address, explorer: Explorer, *, verbose=False):
        self.explorer = explorer
        self.assets = load_assets()
        self.verbose = verbose
        super().__init__(address, ExplorerHandler)

    def handle_error(self, request, client_address):
        """A client that went away (a reset or a broken pipe, as a browser closing a kept-alive
        connection does) is not an error worth a traceback; anything else is printed as before."""
        if isinstance(sys.exc_info()[1], (BrokenPipeError, ConnectionResetError)):
            return
        super().handle_error(request, client_address)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{port}/"


def make_server(explorer: Explorer | None = None, host: str = "127.0.0.1", port: int = 0, *,
                verbose=False, warm=True) -> ExplorerServer:
    """A bound (not yet serving) ExplorerServer; port 0 picks a free port (see ``server.url``).
    ``warm``: compile / load the kernels in the background so that the first frames are fast."""
    explorer = explorer or Explorer()
    server_class = ExplorerServer
    if ":" in host:
        import socket

        server_class = type("ExplorerServer6", (ExplorerServer,), {"address_family": socket.AF_INET6})
    server = server_class((host, port), explorer, verbose=verbose)
    if warm:
        threading.Thread(target=warm_up, args=(explorer,), name="polyshade-warm-up", daemon=True).start()
    return server
