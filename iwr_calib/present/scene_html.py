"""Recording meshcat commands and packing them into one standalone HTML page (no server, no network).

A :class:`SceneRecorder` is a meshcat "window": :class:`meshcat.Visualizer` sends it its
``set_object`` / ``set_transform`` / ``set_property`` / ``set_animation`` / ``delete`` commands and it
keeps the final scene tree (the bookkeeping meshcat's own server does).  :func:`scene_html` writes
the commands, with meshcat's JavaScript viewer (``meshcat/viewer/dist/main.min.js``, three.js
included; inlined gzip-compressed, :func:`viewer_gzip_base64`), into one page that unpacks the
viewer and replays them when opened.  The page has a legend (top left)
and an on-screen label (``<div id="iwr-label">``, bottom left) that scripts may update.
"""

from __future__ import annotations

import base64
import html as _html
import re
import warnings
from pathlib import Path
from typing import Iterable, Sequence

_VIEWER_JS: str | None = None  # cached text of meshcat's main.min.js
_VIEWER_GZ: str | None = None  # ... gzip-compressed, in base64


def uuid_names(obj, start: int = 0) -> dict[str, str]:
    """The uuids of a meshcat command tree (the values of its ``uuid`` keys), in order of appearance,
    each with a short name ``u<start>``, ``u<start + 1>``, ..."""
    names: dict[str, str] = {}

    def collect(x):
        if isinstance(x, dict):
            for k, v in x.items():
                if k == "uuid" and isinstance(v, str) and v not in names:
                    names[v] = f"u{start + len(names)}"
                collect(v)
        elif isinstance(x, list):
            for v in x:
                collect(v)

    collect(obj)
    return names


def rename_uuids(x, names: dict[str, str]):
    """Replace, in place, every string value of the dicts and lists of ``x`` that ``names`` maps; ``x``."""
    if isinstance(x, dict):
        for k, v in x.items():
            x[k] = names.get(v, v) if isinstance(v, str) else rename_uuids(v, names)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            x[i] = names.get(v, v) if isinstance(v, str) else rename_uuids(v, names)
    return x


def import_meshcat():
    """``import meshcat``, without the DeprecationWarning its server module's pyzmq import gives."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)
        import meshcat
        import meshcat.animation  # noqa: F401
        import meshcat.geometry  # noqa: F401
        import meshcat.servers.tree  # noqa: F401
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


class SceneRecorder:
    """A meshcat "window" that records commands instead of sending them to a server.

    It keeps the scene tree exactly as ``meshcat.servers.zmqserver`` does (the last object,
    transform and properties of each path), so :meth:`get_scene` (what
    :meth:`meshcat.Visualizer.static_html` calls) returns the final scene.
    """

    def __init__(self, title: str = "iwr-calib", legend: Sequence[tuple[str, str]] = ()) -> None:
        import_meshcat()
        from meshcat.servers.tree import SceneTree

        self._SceneTree = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None  # the last set_animation command (replayed last)
        self.n_commands = 0
        self._n_uuids = 0
        self.title = title
        self.legend: list[tuple[str, str]] = list(legend)
        self.label = ""
        self.extra_js = ""
        self.data: dict[str, str] = {}  # id -> JSON text, written as <script type="application/json">

    # meshcat.Visualizer's window interface ---------------------------------------------------
    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        if kind == "set_object":
            self._short_uuids(data["object"])
        packed = umsgpack.packb(data)
        self.n_commands += 1
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":  # after every object, so that its targets exist when it loads
            self.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._SceneTree()
                self.animation = None
        else:
            raise ValueError(f"an offline meshcat scene cannot handle {kind!r} commands")

    def _short_uuids(self, obj: dict) -> None:
        """Replace the 36-character uuids meshcat gives each geometry, material and object by short
        ones unique in the page (``u17``): a third of a small object's bytes."""
        names = uuid_names(obj, self._n_uuids + 1)
        self._n_uuids += len(names)
        rename_uuids(obj, names)

    def get_scene(self) -> str:
        return scene_html(self.commands(), title=self.title, legend=self.legend, label=self.label,
                          extra_js=self.extra_js, data=self.data)

    def open(self):
        raise RuntimeError("an offline meshcat scene has no server to open: write it with save_html()")

    def wait(self):
        raise RuntimeError("an offline meshcat scene has no browser connection to wait for")

    def get_image(self):
        raise RuntimeError("an offline meshcat scene cannot capture images; open its HTML in a browser")

    def close(self) -> None:
        pass

    # inspection -----------------------------------------------------------------------------
    def commands(self) -> list[bytes]:
        """The msgpack-encoded commands that rebuild the scene, parents before children, animation last."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def object_paths(self) -> list[str]:
        """Paths (``/meshcat/...``) of all nodes that carry an object."""
        out = []

        def rec(node, prefix):
            for key, child in node.items():
                p = f"{prefix}/{key}"
                if child.object is not None:
                    out.append(p)
                rec(child, p)

        rec(self.tree, "")
        return out


def viewer_js() -> str:
    """The text of meshcat's bundled viewer (three.js + MeshCat), to inline in a page."""
    global _VIEWER_JS
    if _VIEWER_JS is None:
        import_meshcat()
        from meshcat.servers.zmqserver import VIEWER_ROOT

        text = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        if "</script" in text.lower():  # would end the inline <script> early
            text = re.sub(r"</(script)", r"<\\/\1", text, flags=re.IGNORECASE)
        _VIEWER_JS = text
    return _VIEWER_JS


def viewer_gzip_base64() -> str:
    """:func:`viewer_js` gzip-compressed (level 9, no time stamp: the same bytes every time) and in
    base64: 0.29 MB instead of 0.85 MB.  The page unpacks it with the browser's
    ``DecompressionStream`` (Chrome/Edge 80+, Firefox 113+, Safari 16.4+) before it builds the scene."""
    global _VIEWER_GZ
    if _VIEWER_GZ is None:
        import gzip

        _VIEWER_GZ = base64.b64encode(gzip.compress(viewer_js().encode("utf-8"), compresslevel=9, mtime=0)).decode()
    return _VIEWER_GZ


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #iwr-legend {{ position: absolute; left: 8px; top: 8px; padding: 6px 10px; max-width: 45vw;
    background: rgba(255, 255, 255, 0.85); border-radius: 4px; color: #111;
    font: 13px/1.35 sans-serif; pointer-events: none; }}
  #iwr-legend b {{ font-size: 14px; }}
  #iwr-label {{ position: absolute; left: 8px; bottom: 8px; padding: 6px 10px; max-width: 70vw;
    background: rgba(255, 255, 255, 0.9); border-radius: 4px; color: #111; white-space: pre-line;
    font: bold 15px/1.4 sans-serif; pointer-events: none; }}
  #iwr-label:empty {{ display: none; }}
  #iwr-error {{ margin-top: 4px; color: #b00000; font-weight: bold; }}
  #iwr-legend .sw {{ display: inline-block; width: 11px; height: 11px; margin-right: 6px;
    vertical-align: -1px; border: 1px solid #444; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="iwr-legend"><b>{title}</b>{legend}</div>
<div id="iwr-label">{label}</div>
{data}<script id="iwr-viewer-gz" type="application/octet-stream">{viewer_gz}</script>
<script>
var viewer = null;
(function () {{
  function fail(text) {{
    var msg = document.createElement("div");
    msg.id = "iwr-error";
    msg.textContent = text;
    document.getElementById("iwr-legend").appendChild(msg);
  }}
  function start() {{
    try {{
      viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
    }} catch (e) {{
      fail("This browser cannot draw the 3-D scene (WebGL unavailable?): " + e);
      return;
    }}
    var commands = [
{commands}
    ];
    for (var i = 0; i < commands.length; i++) {{
      var s = atob(commands[i]), b = new Uint8Array(s.length);
      for (var k = 0; k < s.length; k++) b[k] = s.charCodeAt(k);
      viewer.handle_command_bytearray(b);
    }}
    requestAnimationFrame(function () {{       // the scene's first frame is drawn: for tests, benchmarks
      requestAnimationFrame(function () {{ document.body.dataset.firstFrameMs = Math.round(performance.now()); }});
    }});
{extra_js}
  }}
  if (typeof DecompressionStream === "undefined") {{
    fail("This browser cannot unpack the 3-D viewer (no DecompressionStream): open the page in Chrome or Edge 80+, "
         + "Firefox 113+ or Safari 16.4+");
    return;
  }}
  var z = atob(document.getElementById("iwr-viewer-gz").textContent), bytes = new Uint8Array(z.length);
  for (var i = 0; i < z.length; i++) bytes[i] = z.charCodeAt(i);
  new Response(new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"))).text().then(function (js) {{
    var el = document.createElement("script");
    el.textContent = js;
    document.head.appendChild(el);
  }}).then(start, function (e) {{ fail("The 3-D viewer could not be unpacked: " + e); }});
}})();
</script>
</body>
</html>
"""


def _json_in_script(text: str) -> str:
    """JSON text that cannot end its ``<script>`` element early (``</`` written ``<\\/``, the same JSON)."""
    return text.replace("</", "<\\/")


def scene_html(commands: Iterable[bytes], *, title: str = "iwr-calib", legend: Sequence[tuple[str, str]] = (),
               label: str = "", extra_js: str = "", data: dict[str, str] | None = None) -> str:
    """A standalone HTML page that replays msgpack-encoded meshcat ``commands`` offline.

    ``legend`` rows are ``(css colour, text)``; an empty colour gives a plain line.  ``label``:
    the initial text of the on-screen label.  ``extra_js`` runs after the commands, with
    ``viewer`` (the :class:`MeshCat.Viewer`) in scope.  ``data``: ``{id: JSON text}``, each
    written as ``<script type="application/json" id="...">`` for ``extra_js`` to read.
    """
    rows = []
    for color, text in legend:
        swatch = f'<span class="sw" style="background:{_html.escape(color)}"></span>' if color else ""
        rows.append(f"<br>{swatch}{_html.escape(text)}")
    cmds = ",\n".join(f'    "{base64.b64encode(c).decode("ascii")}"' for c in commands)
    blocks = "".join(f'<script type="application/json" id="{_html.escape(key)}">{_json_in_script(text)}</script>\n'
                     for key, text in (data or {}).items())
    return _PAGE.format(title=_html.escape(title), legend="".join(rows), label=_html.escape(label),
                        viewer_gz=viewer_gzip_base64(), commands=cmds, extra_js=extra_js, data=blocks)


__all__ = ["SceneRecorder", "scene_html", "viewer_js", "viewer_gzip_base64", "import_meshcat", "uuid_names",
           "rename_uuids"]
