"""A meshcat server that listens on 127.0.0.1 only.

The stock ``meshcat.servers.zmqserver.ZMQWebSocketBridge`` binds its ZeroMQ socket to ``host`` but
starts its web server with ``app.listen(port)``, i.e. on all interfaces. :class:`LocalBridge` makes
that ``listen`` bind ``127.0.0.1``; :class:`LocalServer` runs it on a background thread (its own
asyncio loop) for as long as a ``with`` block lasts.
"""
from __future__ import annotations

import asyncio
import threading

from meshcat.servers.zmqserver import ZMQWebSocketBridge

HOST = "127.0.0.1"


class LocalBridge(ZMQWebSocketBridge):
    """ZMQWebSocketBridge whose ZeroMQ and web sockets are both bound to 127.0.0.1."""

    def __init__(self):
        self.http_servers = []
        super().__init__(host=HOST)

    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_local(port, **kwargs):
            server = listen(port, address=HOST, **kwargs)
            self.http_servers.append(server)
            return server

        app.listen = listen_local
        return app


class LocalServer:
    """``with LocalServer() as srv:`` a running :class:`LocalBridge`; ``srv.zmq_url`` for
    ``meshcat.Visualizer(zmq_url=...)`` and ``srv.web_url`` for the browser."""

    def __enter__(self):
        ready = threading.Event()
        failure = []

        def run():
            asyncio.set_event_loop(asyncio.new_event_loop())
            try:
                self.bridge = LocalBridge()
            except Exception as e:  # reported in the calling thread
                failure.append(e)
                ready.set()
                return
            ready.set()
            self.bridge.run()

        self._thread = threading.Thread(target=run, name="meshcat-server", daemon=True)
        self._thread.start()
        ready.wait()
        if failure:
            raise failure[0]
        self.zmq_url, self.web_url = self.bridge.zmq_url, self.bridge.web_url
        return self

    def __exit__(self, *exc):
        bridge = self.bridge

        def stop():
            for server in bridge.http_servers:
                server.stop()
            bridge.zmq_stream.close(linger=0)
            bridge.ioloop.stop()

        bridge.ioloop.add_callback(stop)
        self._thread.join(timeout=5)
        return False
