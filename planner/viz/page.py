"""What palmgrasp adds to the viewer page: the camera's aim and a legend.

meshcat 0.3.2's orbit controls always look at the world origin and its Python side
cannot move their target. The scene therefore carries the target as the transform of an
empty node, :data:`planner.viz.paths.CAMERA_TARGET_PATH` (drawn right after the camera
position, before anything visible: :func:`planner.viz.scene.set_camera`), and
:data:`PAGE_SCRIPT`, appended to every page (live, :class:`planner.viz.server.ViewerServer`;
saved, :func:`planner.viz.export.save_html`), points the controls at it in the same task
that draws it: the first frame that shows the scene is already framed, whatever the
meshes still loading.

It also gives meshes whose normals are all zero (the UR5's collision STL files) real ones,
so they are shaded instead of black. And it keeps a small legend in the page's lower left
corner (``#palmgrasp-legend``): one line for each kind of object the scene holds
(:data:`LEGEND`: the scene path that must exist, colour swatches, the text), so a saved
page explains itself.

The script sets ``window.palmgrasp_aimed`` to the target it applied (three.js y-up world
coordinates) and ``window.palmgrasp_legend`` to the legend's lines; the browser tests read both.
"""

from __future__ import annotations

import json

from .paths import CAMERA_TARGET_PATH, ROOT
from .primitives import (
    BOX_COLOUR,
    CRITICAL_COLOUR,
    GREEN,
    NORMAL_COLOUR,
    OBSTACLE_COLOUR,
    PALM_COLOUR,
    REACH_COLOUR,
    RED,
    TABLE_COLOUR,
)


def _css(colour: int) -> str:
    return f"#{colour:06x}"


PALM_BODY_COLOUR = 0xD98C33
"""The robot's palm bodies (:data:`planner.robot_model.PALM_COLOR`, 0.85 0.55 0.2)."""


LEGEND: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("palms", (_css(PALM_COLOUR), _css(PALM_BODY_COLOUR)),
     "palm: its contact disk (radius a) and, on the robot, its body; named by its arm"),
    ("cones", (_css(GREEN), _css(RED)),
     "friction cone of a palm, apex at its focal point: green, the other palm lies inside it; red, it does not"),
    ("critical", (_css(CRITICAL_COLOUR),), "dot: the rim point that sets the closure margin"),
    ("box", (_css(BOX_COLOUR),), "the object's bounding box"),
    ("obstacles/table", (_css(TABLE_COLOUR),), "the table (its top is the support plane)"),
    ("obstacles/0", (_css(OBSTACLE_COLOUR),), "obstacle boxes the arms avoid"),
    ("frames", ("#ff0000", "#00c000", "#0000ff"), "palm frame: x, y, z (z = the palm normal)"),
    ("normals", (_css(NORMAL_COLOUR), _css(RED)),
     "palm normal at rest; red: it points back into its own arm (check the mount)"),
    ("reach", (_css(REACH_COLOUR),), "reach sphere: no palm centre of that arm can leave it"),
    ("label", (), "label above: the verdict (FCGC and its margin, or NOT A GRASP and why)"),
    ("title", (), "label above: green, every palm normal points away from its arm; red, one does not"),
)
"""Legend lines: (scene path under :data:`ROOT` that must exist, swatch colours, text)."""

_TARGET = CAMERA_TARGET_PATH.split("/", 1)[1]

PAGE_SCRIPT = """<script>
// palmgrasp (planner.viz.page): aim the orbit controls at the target node as soon as
// it is drawn (meshcat 0.3.2 always targets the world origin), and keep a legend of what
// the scene shows.
(function () {
  const ROOT = __ROOT__, TARGET = __TARGET__, LEGEND = __LEGEND__;
  let aimed = null, shown = '';
  const fixed = new WeakSet();
  const node = (r, path) => path.split('/').reduce((n, k) => n && n.children[k], r);
  function aim(v, r) {
    const t = node(r, TARGET);
    if (!t || !v.controls) return;
    t.object.updateWorldMatrix(true, false);  // its parents too: the z-up root may have moved since
    const e = t.object.matrixWorld.elements, c = [e[12], e[13], e[14]];
    if (aimed && c.every((x, i) => x === aimed[i])) return;
    v.controls.target.set(c[0], c[1], c[2]);
    v.controls.update();
    v.set_dirty();
    aimed = c;
    window.palmgrasp_aimed = c;
  }
  function legend(r) {
    const lines = LEGEND.filter(([path]) => node(r, path));
    const key = lines.map(([path]) => path).join('|');
    if (key === shown) return;
    shown = key;
    let box = document.getElementById('palmgrasp-legend');
    if (!box) {
      box = document.createElement('div');
      box.id = 'palmgrasp-legend';
      box.style.cssText = 'position:absolute;left:8px;bottom:8px;max-width:320px;padding:5px 7px;' +
        'background:rgba(255,255,255,0.85);border-radius:4px;font:11px/1.3 sans-serif;color:#222;' +
        'pointer-events:none;z-index:10';
      document.body.appendChild(box);
    }
    box.innerHTML = '';
    for (const [, colours, text] of lines) {
      const row = document.createElement('div');
      for (const c of colours) {
        const s = document.createElement('span');
        s.style.cssText = 'display:inline-block;width:10px;height:10px;margin-right:3px;' +
          'border:1px solid #555;background:' + c;
        row.appendChild(s);
      }
      row.appendChild(document.createTextNode((colours.length ? ' ' : '') + text));
      box.appendChild(row);
    }
    box.style.display = lines.length ? 'block' : 'none';
    window.palmgrasp_legend = lines.map(([, , text]) => text);
  }
  function normals(v, r) {  // some meshes (the UR5's collision STLs) carry all-zero normals: render black
    const robot = r.children.robot;
    if (!robot) return;
    robot.object.traverse((o) => {
      const g = o.isMesh && o.geometry;
      if (!g || fixed.has(g)) return;
      fixed.add(g);
      const n = g.attributes && g.attributes.normal;
      if (n && n.array.every((x) => x === 0)) { g.computeVertexNormals(); v.set_dirty(); }
    });
  }
  function refresh() {
    const v = window.viewer, m = v && v.scene_tree && v.scene_tree.children.meshcat;
    const r = m && m.children[ROOT];
    if (!r) return;
    aim(v, r);
    legend(r);
    normals(v, r);
  }
  const v = window.viewer;
  if (v && v.handle_command) {  // live pages: right after the command that drew the target
    const handle = v.handle_command.bind(v);
    v.handle_command = (cmd) => { handle(cmd); refresh(); };
  }
  refresh();  // saved pages: every command has run already
  setInterval(refresh, 500);
})();
</script>
""".replace("__ROOT__", json.dumps(ROOT)).replace("__TARGET__", json.dumps(_TARGET)).replace(
    "__LEGEND__", json.dumps(LEGEND))
"""Appended to every viewer page (before ``</body>``); see the module docstring."""
