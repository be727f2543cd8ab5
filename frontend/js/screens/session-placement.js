// Where the sensors go (from the paper), with a small diagram: the first step of a live
// session, and the placement text stored with a new session.

import { h, replace, s } from "../dom.js";
import { button } from "../widgets.js";

export const PLACEMENT = [
  ["pelvis", "Pelvis", "On the sacrum (S2, midway between the two posterior superior iliac spines), aligned with "
    + "the walking direction: the sensor's x axis points up (cranially), its z axis backwards (posteriorly). "
    + "It may be tilted, but must face backwards: its heading defines the body's."],
  ["thigh", "Thighs", "Lateral, on the iliotibial tract about 5 cm above the patella."],
  ["shank", "Shanks", "Lateral, on the lower third of the shank about 5 cm above the lateral malleolus."],
  ["foot", "Feet", "Dorsal, over the 3rd and 4th metatarsals about 3 cm above the toe joints."],
];

function placementDiagram() {
  // a schematic person seen from behind (for the pelvis) and from the side (legs)
  const dot = (x, y, label) => [s("rect", { x: x - 9, y: y - 7, width: 18, height: 14, rx: 3, class: "sensor-box" }),
    s("text", { x: x + 14, y: y + 5, class: "sensor-label" }, label)];
  return s("svg", { viewBox: "0 0 360 250", class: "placement-svg", role: "img",
    "aria-label": "Where the sensors go: pelvis on the sacrum, thigh and shank on the outer side of the leg, foot on top of the foot" },
  s("g", { class: "body" },
    s("circle", { cx: 80, cy: 24, r: 16 }),
    s("line", { x1: 80, y1: 40, x2: 80, y2: 118 }),
    s("line", { x1: 80, y1: 60, x2: 52, y2: 110 }), s("line", { x1: 80, y1: 60, x2: 108, y2: 110 }),
    s("line", { x1: 80, y1: 118, x2: 64, y2: 236 }), s("line", { x1: 80, y1: 118, x2: 96, y2: 236 }),
    s("line", { x1: 240, y1: 118, x2: 248, y2: 176 }), s("line", { x1: 248, y1: 176, x2: 244, y2: 232 }),
    s("line", { x1: 244, y1: 232, x2: 280, y2: 236 }), s("circle", { cx: 236, cy: 24, r: 16 }),
    s("line", { x1: 236, y1: 40, x2: 240, y2: 118 })),
  dot(80, 112, "pelvis (x up, z back)"),
  s("text", { x: 40, y: 248, class: "view-label" }, "from behind"),
  dot(236, 150, "thigh"), dot(236, 208, "shank"), dot(266, 226, "foot"),
  s("text", { x: 210, y: 248, class: "view-label" }, "from the side"));
}

function placementPanel() {
  return h("section", { class: "card placement", "aria-labelledby": "placement-h" },
    h("h2", { id: "placement-h" }, "Place the sensors"),
    h("div", { class: "placement-body" },
      h("ol", { class: "placement-list" }, PLACEMENT.map(([, name, how]) => h("li", {}, h("strong", {}, `${name}: `), how))),
      placementDiagram()),
    h("p", { class: "note" }, "Thigh, shank and foot sensors may sit in any orientation: the standing "
      + "calibration works it out. Strap them firmly (elastic band and Velcro, or double-sided tape) so they "
      + "cannot slide during walking."));
}

/** The placement step of the session workspace `ws` (see session.js). */
export function renderPlacement(ws) {
  ws.disposeChart();
  ws.countdownEl = null;
  const next = button("Sensors are in place: go to calibration", () => {
    ws.step = 1;
    ws.render();
    ws.panel.querySelector("button.btn-primary")?.focus();
  }, "btn btn-primary", { id: "to-calibration" });
  replace(ws.panel, placementPanel(), h("div", { class: "actions" }, next));
}
