"""``uavthreat serve``: the mission-planning page on a local web server.

``uavthreat serve [--scenario NAME|FILE.npz] [--port P] [--host H]`` binds to 127.0.0.1
unless ``--host`` is given, prints the URL and serves until interrupted. The server reads and
writes files only inside the directory it was started in, answers only requests addressed to
its own names (``uavthreat.web.guard``) and compiles its kernels in the background as it
starts. Needs the ``web`` extra.
"""

from __future__ import annotations

import argparse
import os
import sys

__all__ = ["add_arguments", "run"]

HELP = "the mission-planning page on a local web server"
DESCRIPTION = (
    "Serve the mission-planning page: paint threat maps, plan teams, compare strategies "
    "with exact and Monte Carlo numbers, replay episodes, export HTML reports. "
    "Files are read and written only inside the current directory."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME|FILE.npz",
        help="the mission shown first: a registered scenario or a .npz file (default: paper)",
    )
    p.add_argument(
        "--port", type=int, default=8000, help="TCP port (default 8000; 0 = any free port)"
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to bind (default 127.0.0.1, this machine only; 0.0.0.0 exposes the page)",
    )


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port {args.port} is not a TCP port: give 0..65535.")
    import uvicorn  # the 'web' extra: the parser names it when it is missing

    from uavthreat.web.app import create_app
    from uavthreat.web.guard import allowed_hosts
    from uavthreat.web.server import bind, url_of

    if not args.host.strip():  # the socket would take "" as every interface
        raise ValueError(
            f"--host {args.host!r} is empty: give 127.0.0.1 (this machine only) or, to expose "
            "the page on every interface, 0.0.0.0."
        )
    try:  # bound before printing, so --port 0 shows the real port
        sock = bind(args.host, args.port)
    except OSError as exc:  # a port in use, a host that does not resolve
        raise ValueError(
            f"--host {args.host} --port {args.port} cannot be bound ({exc.strerror or exc}): "
            "give a free --port (0 picks one) and a host name or address of this machine."
        ) from None
    try:
        app = create_app(os.getcwd(), args.scenario, allowed_hosts=allowed_hosts(args.host))
    except BaseException:
        sock.close()
        raise
    print(f"uavthreat serve: {url_of(sock)}  (Ctrl+C to stop)", flush=True)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    print("uavthreat serve: stopped", file=sys.stderr)
    return 0
