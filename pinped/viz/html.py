"""A standalone HTML file from meshcat commands, without a server.

``meshcat.Visualizer(window=HtmlWindow())`` records every command; ``Visualizer.static_html()``
then asks the window for the page. The stock server's page replays its scene tree root first, so
the animation comes before the objects it animates; measured in headless Chromium on a scene with
muscle colour tracks, that page logs one "THREE.PropertyBinding: Can not bind to objectName" error
per muscle segment and the colours do not change. Here the commands run synchronously, in the
order they were sent, with meshcat's own viewer script: no such error, colours animate.
"""
from __future__ import annotations

import base64
import json
from pathlib import Path

import meshcat
import umsgpack

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"

PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{margin: 0;}} #meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = {commands};
for (const c of commands) {{
  viewer.handle_command_bytearray(Uint8Array.from(atob(c), ch => ch.charCodeAt(0)));
}}
</script>
</body>
</html>
"""


class HtmlWindow:
    """A meshcat window that keeps the commands it is sent (msgpack, as the server would get them)."""

    def __init__(self, title="pinped"):
        self.title = title
        self.commands = []

    def send(self, command):
        self.commands.append(umsgpack.packb(command.lower()))

    def get_scene(self) -> str:
        """The standalone page replaying every recorded command in order."""
        encoded = [base64.b64encode(c).decode("ascii") for c in self.commands]
        return PAGE.format(title=self.title, viewer_js=VIEWER_JS.read_text(),
                           commands=json.dumps(encoded))
