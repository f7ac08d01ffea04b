"""Running the app on a socket: in the foreground (``uavthreat serve``) or in a thread.

:func:`bind` opens the listening socket first, so ``--port 0`` can print the real port and a
client that connects as soon as the URL is printed waits in the backlog for uvicorn.
:class:`BackgroundServer` serves in a daemon thread (tests and ``benchmarks/bench_web.py``).
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

__all__ = ["bind", "url_of", "BackgroundServer"]


def bind(host: str = "127.0.0.1", port: int = 0) -> socket.socket:
    """A listening TCP socket on ``host:port`` (0 = a free port).

    The socket names its protocol (``IPPROTO_TCP``): asyncio sets ``TCP_NODELAY`` only on
    connections of such sockets, and without it a keep-alive answer written in two parts
    waits for the browser's delayed ACK (40 ms a request).
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    return sock


def url_of(sock: socket.socket) -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


class BackgroundServer:
    """uvicorn serving ``app`` on 127.0.0.1 and a free port in a daemon thread.

    >>> with BackgroundServer(create_app(root)) as server:  # doctest: +SKIP
    ...     urllib.request.urlopen(server.url + "api/info")
    """

    def __init__(self, app: Any, host: str = "127.0.0.1", port: int = 0) -> None:
        import uvicorn

        self.sock = bind(host, port)
        self.url = url_of(self.sock)
        config = uvicorn.Config(app, log_level="warning", lifespan="on")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )

    def start(self, timeout: float = 20.0) -> BackgroundServer:
        self.thread.start()
        deadline = time.monotonic() + timeout
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                self.stop()
                raise RuntimeError(f"the server did not start within {timeout:g} s")
            time.sleep(0.02)
        return self

    def stop(self, timeout: float = 10.0) -> None:
        self.server.should_exit = True
        if self.thread.is_alive():
            self.thread.join(timeout=timeout)
        self.sock.close()

    def __enter__(self) -> BackgroundServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
