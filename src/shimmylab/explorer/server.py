"""The explorer's server: a Bokeh server on this machine only, unless told otherwise.

What the server does and does not do:

* It listens on 127.0.0.1 unless the user names another host, and then the
  command line says so loudly (:func:`shimmylab.explorer.check_host`).
* It accepts websocket connections only from pages it served itself (the
  Origin must be the address it listens on), so another web site open in the
  same browser cannot drive it.
* No request reads or writes a server-side path the page names: the only
  file read is the one named on the command line, once, at start; saving is a
  browser download of text the page already holds; loading is an upload parsed
  in memory (and such a file may not name a model by import path).
* Work is bounded: per page at most one computation running and one waiting
  (:class:`~shimmylab.explorer.jobs.LatestWins`), messages are limited in size,
  and a closed page's session is discarded within a minute.
"""

from __future__ import annotations

import asyncio
import errno
import socket
import sys
import webbrowser
from collections.abc import Callable
from functools import partial

from shimmylab.errors import InputError
from shimmylab.explorer.state import MAX_UPLOAD_BYTES, Base, State, compute, map_axes
from shimmylab.models import Gear
from shimmylab.report.gear import number_text

__all__ = ["serve", "initial_state", "LOOPBACK"]

#: addresses that reach this machine only
LOOPBACK = ("127.0.0.1", "::1", "localhost")
#: a page's session is dropped this long after its page closed [ms]
SESSION_LIFETIME_MS = 30_000
#: how often unused sessions are looked for [ms]
SESSION_CHECK_MS = 10_000


def initial_state(gear: Gear) -> State:
    """The explorer's state for a gear loaded on the command line (SOURCE, --set, --option).

    Parameters
    ----------
    gear : Gear
        The gear the command line loaded.
    """
    base = Base.of_gear(gear)
    sets = {k: number_text(v) for k, v in gear.overrides.items()}
    options = {k: v for k, v in gear.options.items() if base.gear.options.get(k) != v}
    state = State(base, sets, options)
    state.gear()
    return state


def _origins(host: str, port: int) -> list[str]:
    names = {host}
    if host in ("127.0.0.1", "localhost"):
        names |= {"127.0.0.1", "localhost"}
    elif host in ("0.0.0.0", "::", ""):
        names |= {"127.0.0.1", "localhost", socket.gethostname(), socket.getfqdn()}
    return sorted(f"{'[' + n + ']' if ':' in n else n}:{port}" for n in names)


def serve(gear: Gear, *, host: str = "127.0.0.1", port: int = 5006, show: bool = False,
          quit_after: float | None = None, announce: Callable[[str], None] = print) -> None:
    """Run the explorer until interrupted (or for ``quit_after`` seconds).

    Parameters
    ----------
    gear : Gear
        The gear to start from (its source file is read once, now).
    host : str
        Address to listen on (``127.0.0.1``: this machine only).
    port : int
        Port; 0 picks a free one.
    show : bool
        Open the page in the default browser.
    quit_after : float, optional
        Stop by itself after this many seconds.
    announce : callable
        Told the page's address once the server listens.

    Raises
    ------
    InputError
        The address cannot be listened on: ``host`` when it does not resolve or is
        not this machine's, ``port`` when it is in use or not allowed.
    """
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import BaseServer
    from bokeh.server.tornado import BokehTornado
    from bokeh.server.util import bind_sockets
    from tornado.httpserver import HTTPServer
    from tornado.ioloop import IOLoop

    from shimmylab.explorer.app import make_document

    address = "127.0.0.1" if host == "localhost" else host
    state = initial_state(gear)
    axes = map_axes(state.base.gear)
    compute(state, state.gear(), axes[0] if axes else None)  # compile everything once, now
    try:
        sockets, actual = bind_sockets(address, port)
    except OSError as exc:
        # the host is at fault when it does not resolve (getaddrinfo's gaierror) or is no
        # address of this machine (EADDRNOTAVAIL); the port when it is taken or not allowed
        if isinstance(exc, socket.gaierror) or exc.errno == errno.EADDRNOTAVAIL:
            raise InputError(f"host: cannot listen on {address} ({exc.strerror or exc}): no "
                             "address of this machine; give another --host (127.0.0.1: this "
                             "machine only)") from None
        raise InputError(f"port: cannot listen on {address}:{port} "
                         f"({exc.strerror or exc}); give another --port (0: any free one)"
                         ) from None
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    io_loop = IOLoop.current()
    application = Application(FunctionHandler(partial(make_document, state=state)))
    tornado_app = BokehTornado(
        {"/": application}, extra_websocket_origins=_origins(address, actual),
        websocket_max_message_size_bytes=4 * MAX_UPLOAD_BYTES,
        unused_session_lifetime_milliseconds=SESSION_LIFETIME_MS,
        check_unused_sessions_milliseconds=SESSION_CHECK_MS)
    http = HTTPServer(tornado_app, max_body_size=4 * MAX_UPLOAD_BYTES,
                      max_buffer_size=8 * MAX_UPLOAD_BYTES)
    http.add_sockets(sockets)
    server = BaseServer(io_loop, tornado_app, http)
    server.start()
    shown = f"[{address}]" if ":" in address else address
    url = f"http://{shown}:{actual}/"
    announce(f"shimmylab explorer: {url} (Ctrl-C stops it)")
    if quit_after is not None:
        io_loop.call_later(quit_after, io_loop.stop)
    if show:
        io_loop.add_callback(webbrowser.open, url)
    try:
        io_loop.start()
    except KeyboardInterrupt:  # pragma: no cover - interactive
        print("", file=sys.stderr)
    finally:
        server.stop(wait=False)
        http.stop()
        for s in sockets:
            s.close()
        io_loop.close(all_fds=False)
        asyncio.set_event_loop(None)
