"""The gate in front of ``navscope view``'s WebSocket server: only the Foxglove app and local pages may connect.

A WebSocket is not bound by the browser's same-origin policy: without a check, any web page open in the
user's browser could connect to ``ws://127.0.0.1:8765`` and read the run. Browsers always send the page's
``Origin`` with the opening handshake, so the gate reads the handshake's headers and lets the connection
through to the Foxglove SDK's server (listening on a private local port) only when the Origin is

- the Foxglove app (:data:`FOXGLOVE_ORIGINS`: ``https://app.foxglove.dev``, ``https://studio.foxglove.dev``),
- a local file or the desktop app (``null``, ``file://``),
- a page served from this machine (``http(s)://localhost``, ``127.0.0.1``, ``[::1]``, any port),
- or absent (a program, not a browser page: the SDK's own clients, ``websockets``, ...).

Any other Origin gets ``403 Forbidden`` and the connection is closed before a byte of the run is sent.
"""

from __future__ import annotations

import contextlib
import socket
import threading
from urllib.parse import urlsplit

__all__ = ["FOXGLOVE_ORIGINS", "OriginGate", "origin_allowed"]

#: the web app's origins (Foxglove's hosted app)
FOXGLOVE_ORIGINS = ("https://app.foxglove.dev", "https://studio.foxglove.dev")
_LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
_MAX_HEADER = 16 * 1024
_HANDSHAKE_TIMEOUT = 10.0


def origin_allowed(origin: str | None) -> bool:
    """Whether a handshake with this ``Origin`` header (None: no header) may connect (see the module)."""
    if origin is None:
        return True
    o = origin.strip().lower().rstrip("/")
    if o in FOXGLOVE_ORIGINS or o in ("null", "file:", "file://"):
        return True
    try:
        u = urlsplit(o)
        host = u.hostname
        u.port  # noqa: B018  (a malformed port raises)
    except ValueError:
        return False
    return u.scheme in ("http", "https") and host in _LOCAL_HOSTS and not u.path and u.username is None


def _header(head: bytes, name: str) -> tuple[bool, str | None]:
    """(well-formed, the value of header ``name`` or None) of an HTTP request head; several values: malformed."""
    lines = head.decode("latin-1").split("\r\n")
    found: list[str] = []
    for ln in lines[1:]:
        if not ln:
            continue
        key, sep, value = ln.partition(":")
        if not sep:
            return False, None
        if key.strip().lower() == name:
            found.append(value.strip())
    if len(found) > 1:
        return False, None
    return True, (found[0] if found else None)


class OriginGate:
    """Listens on ``(host, port)`` and forwards each connection whose handshake passes :func:`origin_allowed`
    to ``upstream`` (the SDK's server on a private local port)."""

    def __init__(self, host: str, port: int, upstream: tuple[str, int]) -> None:
        self.upstream = upstream
        self.refused = 0
        self._sock = socket.create_server((host, int(port)), family=_family(host), reuse_port=False)
        self._sock.settimeout(0.2)
        self._stop = threading.Event()
        self._conns: set[socket.socket] = set()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._accept, name="navscope-origin-gate", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return int(self._sock.getsockname()[1])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._sock.close()
        with self._lock:
            for c in list(self._conns):
                _close(c)
            self._conns.clear()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            threading.Thread(target=self._handle, args=(conn,), daemon=True).start()

    def _track(self, s: socket.socket, on: bool) -> None:
        with self._lock:
            (self._conns.add if on else self._conns.discard)(s)

    def _handle(self, conn: socket.socket) -> None:
        self._track(conn, True)
        up: socket.socket | None = None
        try:
            conn.settimeout(_HANDSHAKE_TIMEOUT)
            buf = b""
            while b"\r\n\r\n" not in buf:
                chunk = conn.recv(4096)
                if not chunk or len(buf) > _MAX_HEADER:
                    return
                buf += chunk
            head = buf.split(b"\r\n\r\n", 1)[0]
            ok, origin = _header(head, "origin")
            if not ok or not origin_allowed(origin):
                self.refused += 1
                body = (
                    f"navscope view: origin {origin!r} is not allowed (the Foxglove app, file: pages and "
                    "pages of localhost only)\n"
                ).encode("utf-8", "replace")
                conn.sendall(
                    b"HTTP/1.1 403 Forbidden\r\nContent-Type: text/plain; charset=utf-8\r\n"
                    + f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n".encode()
                    + body
                )
                return
            up = socket.create_connection(self.upstream, timeout=5.0)
            self._track(up, True)
            conn.settimeout(None)
            up.settimeout(None)
            up.sendall(buf)
            back = threading.Thread(target=_pump, args=(up, conn), daemon=True)
            back.start()
            _pump(conn, up)
            back.join()
        except OSError:
            return
        finally:
            _close(conn)
            self._track(conn, False)
            if up is not None:
                _close(up)
                self._track(up, False)


def _pump(src: socket.socket, dst: socket.socket) -> None:
    try:
        while True:
            data = src.recv(65536)
            if not data:
                break
            dst.sendall(data)
    except OSError:
        pass
    finally:
        with contextlib.suppress(OSError):
            dst.shutdown(socket.SHUT_WR)


def _close(s: socket.socket) -> None:
    with contextlib.suppress(OSError):
        s.shutdown(socket.SHUT_RDWR)
    s.close()


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET
