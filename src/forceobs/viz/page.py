"""The HTML page around the Meshcat viewer: legend overlay, static export and the served page.

Both pages intercept one extra command: ``set_property`` on ``/forceobs/legend`` puts its value
(HTML) into the legend box. A stock Meshcat page just stores it on an empty group, harmlessly.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import meshcat

#: Scene path whose ``html`` property is the legend box's content.
LEGEND_PATH = "/forceobs/legend"

VIEWER_DIST = Path(meshcat.__file__).resolve().parent / "viewer" / "dist"

_STYLE = """
body { margin: 0; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#forceobs-legend { position: absolute; left: 8px; top: 8px; padding: 6px 10px;
  font: 13px/1.45 sans-serif; color: #111; background: rgba(255,255,255,0.85);
  border-radius: 4px; max-width: 40vw; pointer-events: none; }
#forceobs-legend:empty { display: none; }
#forceobs-legend .sw { display: inline-block; width: 22px; height: 4px; margin: 0 6px 3px 0;
  vertical-align: middle; }
#forceobs-legend .title { font-weight: bold; }
"""

_HOOK = """
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {
  var base = viewer.handle_command.bind(viewer);
  viewer.handle_command = function (cmd) {
    if (cmd.type === "set_property" && cmd.path === %(legend)s) {
      document.getElementById("forceobs-legend").innerHTML = cmd.value;
      return;
    }
    var out = base(cmd);
    if (cmd.type === "set_animation") forceobsSeekFromHash();
    return out;
  };
})();
// open the page as page.html#t=2.5 to stop the animation at 2.5 s (its own clock)
function forceobsSeekFromHash() {
  var m = /(?:^|[#&])t=([0-9.eE+-]+)/.exec(location.hash || "");
  if (!m) return;
  var t = parseFloat(m[1]);
  if (!isFinite(t)) return;
  var a = viewer.animator;
  a.play();
  a.seek(t);
  a.pause();
  a.time = t;
  document.body.setAttribute("data-forceobs-time", String(t));
}
"""

_STATIC_LOADER = """
(function () {
  var cmds = %(commands)s;
  for (var i = 0; i < cmds.length; i++) {
    var raw = atob(cmds[i]);
    var bytes = new Uint8Array(raw.length);
    for (var k = 0; k < raw.length; k++) bytes[k] = raw.charCodeAt(k);
    viewer.handle_command_bytearray(bytes);
  }
  document.body.setAttribute("data-forceobs-ready", "1");
})();
"""

_LIVE_LOADER = """
try { viewer.connect(); } catch (e) { console.info("no Meshcat websocket server: ", e); }
"""


def _page(title: str, script_tag: str, loader: str) -> str:
    hook = _HOOK % {"legend": json.dumps(LEGEND_PATH)}
    return (
        "<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        "<div id=\"meshcat-pane\"></div>\n<div id=\"forceobs-legend\"></div>\n"
        f"{script_tag}\n<script>{hook}{loader}</script>\n</body>\n</html>\n"
    )


def static_page(commands_b64: list[str], title: str = "forceobs view") -> str:
    """A self-contained page: Meshcat's viewer inlined, ``commands_b64`` (msgpack Meshcat
    commands, base64, in replay order) embedded."""
    js = (VIEWER_DIST / "main.min.js").read_text(encoding="utf-8")
    js = js.replace("</script", "<\\/script")
    loader = _STATIC_LOADER % {"commands": json.dumps(commands_b64)}
    return _page(title, f"<script>{js}</script>", loader)


def live_page(title: str = "forceobs view") -> str:
    """The page the server hands out: loads ``main.min.js`` beside it and connects back."""
    return _page(title, "<script type=\"text/javascript\" src=\"main.min.js\"></script>",
                 _LIVE_LOADER)


def legend_html(rows: list[tuple[int | None, str]], title: str = "") -> str:
    """Legend box content: one row per (colour or ``None``, text); text is escaped."""
    from forceobs.viz.colors import css

    parts = [f"<div class=\"title\">{html.escape(title)}</div>"] if title else []
    for color, text in rows:
        sw = ""
        if color is not None:
            sw = f"<span class=\"sw\" style=\"background:{css(color)}\"></span>"
        parts.append(f"<div>{sw}{html.escape(text)}</div>")
    return "".join(parts)
