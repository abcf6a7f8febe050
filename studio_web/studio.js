// epc_ros studio page: the person at the simulated vehicle (served by epc_ros/nodes/studio.py).
// Sends one input message per tick (SEND_PERIOD_MS) while a control is held and a release
// when it is let go; the studio publishes each once and a neutral sample on release, close or
// silence. Everything it draws comes from the graph (ground truth, epc/state, the path).
"use strict";

const SEND_PERIOD_MS = 33;          // ~30 Hz while a control is held (>= 20 Hz required)
const STICK_RADIUS_PX = 90;
const HANDLE_FORCE_N_PER_PX = 0.4;  // Scooter: drag distance to force
const TORQUE_STEP_NM = 1.0;         // Scooter: one wheel notch of torque
const PAD_DEADZONE = 0.05;

const studio = {
  socket: null, role: null, scene: null, live: null, settings: [], trail: [],
  held: null,          // "stick" | "keys" | "pad" | null: which control is held
  stick: [0, 0],       // lateral (+ left), forward (+ forward), in [-1, 1]
  wrench: [0, 0, 0],   // Scooter handle: f_x, f_y (N), t_z (N*m), base frame
  sent: 0, refused: [], results: [],
  view: { scale: 60, cx: 0, cy: 0, follow: true },
  waypoints: [],       // the drawn path's clicked waypoints [x_m, y_m], odom frame
  plotFields: { state: [], truth: [] },
  plots: [],           // {x, y, points: [[stamp_ns, x, y]]}: what each plot draws
  latestRow: { state: null, truth: null },
  runs: [], compareChecked: new Set(), comparison: null, savedScenario: null,
};
window.studio = studio;

const $ = (id) => document.getElementById(id);
const token = new URLSearchParams(location.search).get("token") || "";

function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
  studio.socket = socket;
  socket.onopen = () => { setBadge("connected", "ok"); };
  socket.onclose = () => { setBadge("disconnected", "bad"); studio.held = null; };
  socket.onmessage = (event) => onMessage(JSON.parse(event.data));
}

function setBadge(text, kind) {
  const badge = $("connection");
  badge.textContent = studio.role ? `${text} (${studio.role})` : text;
  badge.className = `badge ${kind}`;
}

function send(document) {
  if (studio.socket && studio.socket.readyState === WebSocket.OPEN) {
    studio.socket.send(JSON.stringify(document));
    studio.sent += 1;
  }
}

function onMessage(message) {
  if (message.type === "hello") {
    studio.role = message.role;
    setBadge("connected", "ok");
    onScene(message);
  } else if (message.type === "scene") {
    onScene(message);
  } else if (message.type === "state") {
    studio.live = message;
    if (message.pose) {
      const last = studio.trail[studio.trail.length - 1];
      if (!last || Math.hypot(last[0] - message.pose[0], last[1] - message.pose[1]) > 0.02) {
        studio.trail.push([message.pose[0], message.pose[1], message.alpha || 0]);
        if (studio.trail.length > 20000) studio.trail.shift();
      }
    }
    showNumbers(message);
    markDirty();
  } else if (message.type === "settings") {
    studio.settings = message.settings;
    showSettings();
  } else if (message.type === "parameter_result") {
    studio.results.push(message);
    const line = $("setting-result");
    line.textContent = message.successful
      ? `${message.node}: ${message.name} = ${message.value}`
      : `${message.node} refused ${message.name} = ${message.value}: ${message.reason}`;
    line.className = message.successful ? "accepted" : "refused";
  } else if (message.type === "reset_result") {
    studio.results.push(message);
    studio.trail = [];
    const line = $("control-result");
    line.textContent = message.successful ? "reset" : `reset refused: ${message.reason}`;
    line.className = message.successful ? "" : "refused";
  } else if (message.type === "refused") {
    studio.refused.push(message);
  } else if (message.type === "samples") {
    onSamples(message);
  } else if (message.type === "setup_result" || message.type === "obstacle_result"
             || message.type === "setup_saved") {
    onSetupAnswer(message);
  } else if (message.type === "runs") {
    studio.runs = message.runs;
    showRuns();
  } else if (message.type === "play_result" || message.type === "compare_result") {
    onRunAnswer(message);
  }
}

function onScene(scene) {
  studio.scene = { ...(studio.scene || {}), ...scene };
  markDirty();
  $("vehicle").textContent = `· ${studio.scene.vehicle}`;
  $("input-hint").textContent = studio.scene.vehicle === "scooter"
    ? "drag the handle: push (up = forward, sideways = lateral); wheel or shift+drag: torque"
    : "hold and drag the stick (or arrow keys): the deadman is the hold";
  if (scene.settings) { studio.settings = scene.settings; showSettings(); }
  if (scene.bundled_paths) showBundledPaths(scene.bundled_paths);
  if (scene.plot_fields) showPlotFields(scene.plot_fields);
}

// --- numbers ------------------------------------------------------------------------------
const fixed = (value, digits) => (value === undefined || value === null) ? "-" : value.toFixed(digits);
function showNumbers(live) {
  $("num-time").textContent = `${fixed(live.time_s, 2)} s`;
  $("num-mode").textContent = (live.mode || "-") + (live.locked ? " (held)" : "");
  $("num-s").textContent = `${fixed(live.s_m, 3)} m`;
  $("num-y").textContent = `${fixed(live.y_m, 3)} m`;
  $("num-theta").textContent = `${fixed(live.heading_error_rad, 3)} rad`;
  $("num-speed").textContent = `${fixed(live.speed_mps, 3)} m/s`;
  $("num-alpha").textContent = fixed(live.alpha, 3);
  $("num-normal").textContent = fixed(live.normal_input, 3);
  $("num-distance").textContent = `${fixed(live.distance_m, 2)} m`;
  $("num-held").textContent = live.held ? "yes" : "no";
  $("num-reason").textContent = live.reason || "-";
  const counts = live.counts || {};
  $("num-refused").textContent = ["oversized", "malformed", "too_frequent", "refused_sockets"]
    .map((key) => `${key} ${counts[key] || 0}`).join(" · ");
}

// --- settings -----------------------------------------------------------------------------
function showFieldValue(setting, field) {
  if (setting.type === "bool") field.checked = Boolean(setting.value);
  else field.value = String(setting.value);
}

function showSettings() {
  const form = $("settings");
  const focused = document.activeElement && document.activeElement.dataset
    ? document.activeElement.dataset.name : null;
  // The same settings as shown: their values updated in place (fields and buttons stay the
  // same elements, so a person, or a test, holding one is not left with a stale one), never
  // the field being edited.
  const fields = studio.settings.map((setting) => document.getElementById(`setting-${setting.name}`));
  if (fields.length && fields.every((field) => field && form.contains(field))
      && form.querySelectorAll("[data-name]").length === fields.length) {
    studio.settings.forEach((setting, i) => {
      if (setting.name !== focused) showFieldValue(setting, fields[i]);
    });
    return;
  }
  if (focused) return;  // never rebuild under a field being edited
  form.textContent = "";
  for (const setting of studio.settings) {
    const label = document.createElement("label");
    label.textContent = setting.name + (setting.unit ? ` (${setting.unit})` : "");
    label.title = setting.description;
    let field;
    if (setting.choices) {
      field = document.createElement("select");
      for (const [value, name] of setting.choices) {
        const option = document.createElement("option");
        option.value = String(value);
        option.textContent = `${value}: ${name}`;
        field.appendChild(option);
      }
    } else if (setting.type === "bool") {
      field = document.createElement("input");
      field.type = "checkbox";
    } else {
      field = document.createElement("input");
      field.type = setting.type === "str" ? "text" : "number";
      field.step = "any";
    }
    showFieldValue(setting, field);
    field.id = `setting-${setting.name}`;
    field.dataset.name = setting.name;
    const button = document.createElement("button");
    button.type = "button";
    button.textContent = "Set";
    button.id = `set-${setting.name}`;
    button.onclick = () => setSetting(studio.settings.find((s) => s.name === setting.name) || setting, field);
    form.append(label, field, button);
  }
}

function setSetting(setting, field) {
  let value;
  if (setting.type === "bool") value = field.checked;
  else if (setting.type === "str") value = field.value;
  else {
    value = Number(field.value);
    if (!Number.isFinite(value)) {
      $("setting-result").textContent = `${setting.name}: not a number`;
      $("setting-result").className = "refused";
      return;
    }
    if (setting.type === "int" && !Number.isInteger(value)) value = field.value;  // the node says why
  }
  field.blur();
  send({ type: "set_parameter", node: setting.node, name: setting.name, value });
}

// --- controls -----------------------------------------------------------------------------
$("start").onclick = () => send({ type: "start" });
$("abort").onclick = () => { studio.held = null; send({ type: "abort" }); };
$("reset").onclick = () => {
  studio.held = null;
  send({ type: "reset", x_m: Number($("reset-x").value), y_m: Number($("reset-y").value),
         yaw_rad: Number($("reset-yaw").value) });
};
$("follow").onchange = (event) => { studio.view.follow = event.target.checked; };

function sendInput() {
  if (!studio.held) return;
  if (studio.scene && studio.scene.vehicle === "scooter") {
    const [fx, fy, tz] = studio.wrench;
    send({ type: "wrench", force_x_n: fx, force_y_n: fy, torque_z_nm: tz });
  } else {
    send({ type: "joy", lateral: studio.stick[0], forward: studio.stick[1], enabled: true });
  }
}
setInterval(sendInput, SEND_PERIOD_MS);

function hold(control) { const first = !studio.held; studio.held = control; markDirty(); if (first) sendInput(); }
function release(control) {
  if (studio.held !== control) return;
  studio.held = null;
  studio.stick = [0, 0];
  studio.wrench = [0, 0, 0];
  send({ type: "release" });
}

// The on-screen stick (wheelchair) or handle (Scooter), by pointer: mouse, pen and touch.
const stick = $("stick");
// Within CENTRE_PX of the centre is the centre: a press there is exactly 0 wherever the
// layout puts the stick (a fractional position would otherwise give +-0.01).
const CENTRE_PX = 1.5;
function stickFromEvent(event) {
  const box = stick.getBoundingClientRect();
  const centred = (v) => (Math.abs(v) < CENTRE_PX ? 0 : v);
  const dx = centred(event.clientX - box.left - box.width / 2);
  const dy = centred(event.clientY - box.top - box.height / 2);
  if (studio.scene && studio.scene.vehicle === "scooter") {
    const limit = 80;
    const clamp = (v) => Math.max(-limit, Math.min(limit, v));
    studio.wrench[0] = clamp(-dy * HANDLE_FORCE_N_PER_PX);
    studio.wrench[1] = event.shiftKey ? 0 : clamp(-dx * HANDLE_FORCE_N_PER_PX);
    if (event.shiftKey) studio.wrench[2] = Math.max(-20, Math.min(20, -dx * 0.1));
  } else {
    const norm = Math.hypot(dx, dy) / STICK_RADIUS_PX;
    const scale = norm > 1 ? 1 / norm : 1;
    // In steps of 0.01, as a joystick driver's counts: a press on the centre is exactly 0.
    const axis = (v) => Math.round(100 * Math.max(-1, Math.min(1, v / STICK_RADIUS_PX * scale))) / 100 || 0;
    studio.stick = [axis(-dx), axis(-dy)];
  }
}
// Held from the press on the stick until that pointer is lifted anywhere on the page (moves
// and lifts are followed on the document, so a drag beyond the stick keeps driving).
let stickPointer = null;
stick.addEventListener("pointerdown", (event) => {
  stickPointer = event.pointerId;
  stickFromEvent(event);
  hold("stick");
});
document.addEventListener("pointermove", (event) => {
  if (studio.held === "stick" && event.pointerId === stickPointer) stickFromEvent(event);
});
for (const name of ["pointerup", "pointercancel"]) {
  document.addEventListener(name, (event) => {
    if (event.pointerId === stickPointer) { stickPointer = null; release("stick"); }
  });
}
stick.addEventListener("wheel", (event) => {
  if (!studio.scene || studio.scene.vehicle !== "scooter") return;
  event.preventDefault();
  studio.wrench[2] = Math.max(-20, Math.min(20, studio.wrench[2] - Math.sign(event.deltaY) * TORQUE_STEP_NM));
}, { passive: false });

// Arrow keys: held keys deflect the stick fully (the hold is the deadman).
const keys = new Set();
function stickFromKeys() {
  const lateral = (keys.has("ArrowLeft") ? 1 : 0) - (keys.has("ArrowRight") ? 1 : 0);
  const forward = (keys.has("ArrowUp") ? 1 : 0) - (keys.has("ArrowDown") ? 1 : 0);
  if (studio.scene && studio.scene.vehicle === "scooter") studio.wrench = [30 * forward, 30 * lateral, 0];
  else studio.stick = [lateral, forward];
}
document.addEventListener("keydown", (event) => {
  if (!event.key.startsWith("Arrow") || event.target.tagName === "INPUT") return;
  event.preventDefault();
  keys.add(event.key);
  stickFromKeys();
  hold("keys");
});
document.addEventListener("keyup", (event) => {
  if (!keys.delete(event.key)) return;
  if (keys.size) stickFromKeys(); else release("keys");
});
window.addEventListener("blur", () => { keys.clear(); release("keys"); release("stick"); release("pad"); });

// Gamepad API: left stick (Gamepad axes: + = right, + = down), button 0 held = deadman.
let padIndex = null;
window.addEventListener("gamepadconnected", (event) => {
  padIndex = event.gamepad.index;
  $("gamepad").textContent = `gamepad: ${event.gamepad.id} (hold button 0 to drive)`;
});
window.addEventListener("gamepaddisconnected", () => { padIndex = null; release("pad"); $("gamepad").textContent = "no gamepad"; });
function pollPad() {
  if (padIndex === null || !navigator.getGamepads) return;
  const pad = navigator.getGamepads()[padIndex];
  if (!pad) return;
  const dead = (v) => (Math.abs(v) < PAD_DEADZONE ? 0 : Math.max(-1, Math.min(1, v)));
  const pressed = pad.buttons.length > 0 && pad.buttons[0].pressed;
  if (pressed && studio.held !== "stick" && studio.held !== "keys") {
    if (studio.scene && studio.scene.vehicle === "scooter") {
      studio.wrench = [-dead(pad.axes[1]) * 40, -dead(pad.axes[0]) * 40,
                       pad.axes.length > 2 ? -dead(pad.axes[2]) * 10 : 0];
    } else {
      studio.stick = [-dead(pad.axes[0]), -dead(pad.axes[1])];
    }
    hold("pad");
  } else if (!pressed) {
    release("pad");
  }
}
setInterval(pollPad, SEND_PERIOD_MS);

// --- drawing ------------------------------------------------------------------------------
const view = $("view");
// A press and lift within CLICK_SLOP_PX is a click (obstacle or waypoint); more is a pan.
const CLICK_SLOP_PX = 4;
let drag = null;
view.addEventListener("pointerdown", (event) => {
  drag = { last: [event.clientX, event.clientY], first: [event.clientX, event.clientY], panned: false };
  view.setPointerCapture(event.pointerId);
});
view.addEventListener("pointermove", (event) => {
  if (!drag) return;
  if (!drag.panned && Math.hypot(event.clientX - drag.first[0], event.clientY - drag.first[1]) <= CLICK_SLOP_PX) return;
  drag.panned = true;
  studio.view.follow = false;
  $("follow").checked = false;
  studio.view.cx -= (event.clientX - drag.last[0]) / studio.view.scale;
  studio.view.cy += (event.clientY - drag.last[1]) / studio.view.scale;
  drag.last = [event.clientX, event.clientY];
});
view.addEventListener("pointerup", (event) => {
  const click = drag && !drag.panned;
  drag = null;
  if (click) onViewClick(pageToWorld(event.clientX, event.clientY));
});
view.addEventListener("wheel", (event) => {
  event.preventDefault();
  studio.view.scale = Math.max(5, Math.min(600, studio.view.scale * (event.deltaY < 0 ? 1.15 : 1 / 1.15)));
}, { passive: false });

function alphaColour(alpha) {  // 0 (guided, blue) .. 0.9 (most elastic, red)
  const t = Math.max(0, Math.min(1, (alpha || 0) / 0.9));
  return `rgb(${Math.round(40 + 200 * t)}, ${Math.round(90 + 40 * (1 - t))}, ${Math.round(220 - 190 * t)})`;
}

function drawView() {
  const context = view.getContext("2d");
  const { width, height } = view;
  const v = studio.view;
  const live = studio.live || {};
  if (v.follow && live.pose) { v.cx = live.pose[0]; v.cy = live.pose[1]; }
  const px = (x, y) => [width / 2 + (x - v.cx) * v.scale, height / 2 - (y - v.cy) * v.scale];
  context.clearRect(0, 0, width, height);
  // grid, 1 m
  context.strokeStyle = "#eee";
  context.lineWidth = 1;
  const left = v.cx - width / 2 / v.scale, right = v.cx + width / 2 / v.scale;
  const bottom = v.cy - height / 2 / v.scale, top = v.cy + height / 2 / v.scale;
  if (v.scale > 8) {
    for (let x = Math.floor(left); x <= right; x += 1) { const [a] = px(x, 0); context.beginPath(); context.moveTo(a, 0); context.lineTo(a, height); context.stroke(); }
    for (let y = Math.floor(bottom); y <= top; y += 1) { const [, b] = px(0, y); context.beginPath(); context.moveTo(0, b); context.lineTo(width, b); context.stroke(); }
  }
  const scene = studio.scene || {};
  if (scene.path && scene.path.length) {
    context.strokeStyle = "#999";
    context.lineWidth = 3;
    context.setLineDash([8, 6]);
    context.beginPath();
    scene.path.forEach(([x, y], i) => { const [a, b] = px(x, y); if (i) context.lineTo(a, b); else context.moveTo(a, b); });
    context.stroke();
    context.setLineDash([]);
  }
  for (const [x, y, r] of scene.obstacles || []) {
    const [a, b] = px(x, y);
    context.fillStyle = "#555";
    context.beginPath(); context.arc(a, b, r * v.scale, 0, 2 * Math.PI); context.fill();
  }
  context.lineWidth = 2;
  for (let i = 1; i < studio.trail.length; i += 1) {
    const [x0, y0] = studio.trail[i - 1], [x1, y1, alpha] = studio.trail[i];
    context.strokeStyle = alphaColour(alpha);
    const [a0, b0] = px(x0, y0), [a1, b1] = px(x1, y1);
    context.beginPath(); context.moveTo(a0, b0); context.lineTo(a1, b1); context.stroke();
  }
  if (live.projection) {
    const [a, b] = px(live.projection[0], live.projection[1]);
    context.fillStyle = "#1a7f37";
    context.beginPath(); context.arc(a, b, 5, 0, 2 * Math.PI); context.fill();
  }
  if (live.pose && scene.footprint) {
    const [x, y, yaw] = live.pose;
    const c = Math.cos(yaw), s = Math.sin(yaw);
    context.fillStyle = alphaColour(live.alpha);
    context.globalAlpha = 0.55;
    context.beginPath();
    scene.footprint.forEach(([fx, fy], i) => {
      const [a, b] = px(x + c * fx - s * fy, y + s * fx + c * fy);
      if (i) context.lineTo(a, b); else context.moveTo(a, b);
    });
    context.closePath(); context.fill();
    context.globalAlpha = 1;
    context.strokeStyle = "#222";
    context.stroke();
    const [a0, b0] = px(x, y), [a1, b1] = px(x + 0.6 * c, y + 0.6 * s);
    context.lineWidth = 3;
    context.beginPath(); context.moveTo(a0, b0); context.lineTo(a1, b1); context.stroke();
  }
  context.fillStyle = "#333";
  context.fillText(`1 m = ${v.scale.toFixed(0)} px · colour: α (blue 0 → red 0.9)`, 8, height - 8);
}

function threshold() {
  const setting = studio.settings.find((s) => s.name === "elastic_translation.threshold");
  return setting ? Number(setting.value) : 0.15;
}

function drawStick() {
  const context = stick.getContext("2d");
  const { width, height } = stick;
  const cx = width / 2, cy = height / 2, r = STICK_RADIUS_PX;
  context.clearRect(0, 0, width, height);
  if (studio.scene && studio.scene.vehicle === "scooter") {
    context.strokeStyle = "#777";
    context.strokeRect(cx - r, cy - r, 2 * r, 2 * r);
    context.fillStyle = "#555";
    context.fillText("handle", cx - 16, cy + 4);
    const [fx, fy, tz] = studio.wrench;
    context.strokeStyle = "#c23b32"; context.lineWidth = 3;
    context.beginPath(); context.moveTo(cx, cy);
    context.lineTo(cx - fy / HANDLE_FORCE_N_PER_PX, cy - fx / HANDLE_FORCE_N_PER_PX); context.stroke();
    context.fillText(`f ${fx.toFixed(1)}, ${fy.toFixed(1)} N  τ ${tz.toFixed(1)} N·m`, 8, height - 8);
    return;
  }
  // Table 5.1's regions: forward (y > 0) / backward (y < 0) / stop (y = 0); elastic where
  // the lateral deflection exceeds the threshold, guided inside it.
  const t = threshold() * r;
  context.fillStyle = "#e8f1fb"; context.fillRect(cx - r, cy - r, 2 * r, r);         // forward
  context.fillStyle = "#fbeee8"; context.fillRect(cx - r, cy, 2 * r, r);             // backward
  context.fillStyle = "rgba(250, 200, 60, 0.25)";
  context.fillRect(cx - r, cy - r, r - t, 2 * r); context.fillRect(cx + t, cy - r, r - t, 2 * r);  // elastic
  context.strokeStyle = "#888";
  context.beginPath(); context.arc(cx, cy, r, 0, 2 * Math.PI); context.stroke();
  context.beginPath(); context.moveTo(cx - r, cy); context.lineTo(cx + r, cy); context.stroke();
  context.fillStyle = "#555";
  context.fillText("forward", cx - 20, cy - r + 14); context.fillText("backward", cx - 24, cy + r - 6);
  context.fillText("elastic", cx - r + 2, cy - 4); context.fillText("elastic", cx + r - 36, cy - 4);
  context.fillText("guided", cx - 16, cy + 14);
  const [lateral, forward] = studio.stick;
  context.fillStyle = studio.held ? "#2d6cdf" : "#999";
  context.beginPath(); context.arc(cx - lateral * r, cy - forward * r, 16, 0, 2 * Math.PI); context.fill();
}

// Redraw only when something changed (a state message, a control, the view): software
// rendering of a full canvas at 60 Hz would starve the input timers on a busy machine.
let dirty = true;
function markDirty() { dirty = true; }
for (const name of ["pointermove", "pointerdown", "pointerup", "wheel", "keydown", "keyup"]) {
  document.addEventListener(name, markDirty, { passive: true });
}
function frame() {
  if (dirty) { dirty = false; drawView(); drawWaypoints(); drawStick(); drawPlots(); }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);


// --- the view's coordinates -------------------------------------------------------------------
// The top view maps the odom frame (m, x right, y up) to canvas pixels around the view's
// centre; these two are its inverse and, for tests, its forward map in CSS px from the
// canvas's centre (what a pointer offset from the element's centre is).
function pageToWorld(clientX, clientY) {
  const box = view.getBoundingClientRect();
  const a = (clientX - box.left) * view.width / box.width, b = (clientY - box.top) * view.height / box.height;
  const v = studio.view;
  return [v.cx + (a - view.width / 2) / v.scale, v.cy - (b - view.height / 2) / v.scale];
}
studio.worldToOffset = (x, y) => {
  const box = view.getBoundingClientRect(), v = studio.view;
  return [(x - v.cx) * v.scale * box.width / view.width, -(y - v.cy) * v.scale * box.height / view.height];
};
studio.setView = (cx, cy, scale) => {
  studio.view.follow = false; $("follow").checked = false;
  studio.view.cx = cx; studio.view.cy = cy; studio.view.scale = scale; markDirty();
};

// --- set-up: path, initial pose, obstacles by click -------------------------------------------
const centimetre = (v) => Math.round(v * 100) / 100;
function onViewClick([x, y]) {
  const mode = $("click-mode").value;
  if (mode === "waypoint") {
    studio.waypoints.push([centimetre(x), centimetre(y)]);
    $("source-drawn").checked = true;
    $("waypoint-count").textContent = String(studio.waypoints.length);
    markDirty();
  } else if (mode === "obstacle") {
    const hit = ((studio.scene || {}).obstacles || []).find(([ox, oy, r]) => Math.hypot(x - ox, y - oy) <= r);
    if (hit) send({ type: "remove_obstacle", id: hit[3] });
    else send({ type: "add_obstacle", x_m: centimetre(x), y_m: centimetre(y), radius_m: Number($("obstacle-radius").value) });
  }
}

function showBundledPaths(names) {
  const select = $("bundled-path");
  if (select.options.length === names.length) return;
  select.textContent = "";
  for (const name of names) {
    const option = document.createElement("option");
    option.value = name; option.textContent = name;
    select.appendChild(option);
  }
}

$("clear-waypoints").onclick = () => { studio.waypoints = []; $("waypoint-count").textContent = "0"; markDirty(); };
$("apply-setup").onclick = () => {
  const drawn = $("source-drawn").checked;
  const path = drawn ? { waypoints: studio.waypoints } : { bundled: $("bundled-path").value };
  send({ type: "apply_setup", path, lateral_m: Number($("setup-lateral").value),
         heading_error_rad: Number($("setup-heading").value) });
};
$("save-setup").onclick = () => {
  send({ type: "save_setup", name: $("setup-name").value, duration_s: Number($("setup-duration").value) });
};

function onSetupAnswer(message) {
  studio.results.push(message);
  const line = $("setup-result");
  const what = { setup_result: "set-up applied", obstacle_result: "obstacle request sent", setup_saved: "set-up saved" }[message.type];
  line.textContent = message.successful ? what + (message.file ? `: ${message.file}` : "") : `refused: ${message.reason}`;
  line.className = message.successful ? "" : "refused";
  if (message.type === "setup_result" && message.successful) {
    // The smoothed path, drawn before Start (the latched path definition follows).
    studio.scene = { ...(studio.scene || {}), path: message.path };
    studio.trail = [];
    markDirty();
  }
  if (message.type === "setup_saved" && message.successful) {
    studio.savedScenario = message.scenario;
    const link = $("setup-download");
    if (link.href) URL.revokeObjectURL(link.href);
    link.href = URL.createObjectURL(new Blob([message.scenario], { type: "application/x-yaml" }));
    link.download = `${message.name}.yaml`;
    link.hidden = false;
  }
}

// The drawn waypoints over the view (drawView draws the rest).
function drawWaypoints() {
  if (!studio.waypoints.length) return;
  const context = view.getContext("2d"), v = studio.view;
  const px = (x, y) => [view.width / 2 + (x - v.cx) * v.scale, view.height / 2 - (y - v.cy) * v.scale];
  context.strokeStyle = "#2d6cdf"; context.fillStyle = "#2d6cdf"; context.lineWidth = 1;
  context.beginPath();
  studio.waypoints.forEach(([x, y], i) => { const [a, b] = px(x, y); if (i) context.lineTo(a, b); else context.moveTo(a, b); });
  context.stroke();
  for (const [x, y] of studio.waypoints) { const [a, b] = px(x, y); context.fillRect(a - 3, b - 3, 6, 6); }
}

// --- live plots: any ElasticState or ground-truth field against time or another field -------
const PLOT_POINTS = 3000;  // per plot: a minute of a 50 Hz topic
const PLOT_COLOURS = ["#2d6cdf", "#c23b32", "#3c9a4a", "#8a4fbf", "#d08a1f", "#333"];

function showPlotFields(fields) {
  studio.plotFields = fields;
  const names = [...fields.state.map((f) => `state.${f}`), ...fields.truth.map((f) => `truth.${f}`)];
  for (const [id, extra] of [["plot-y", []], ["plot-x", ["time"]]]) {
    const select = $(id);
    if (select.options.length) continue;
    for (const name of [...extra, ...names]) {
      const option = document.createElement("option");
      option.value = name; option.textContent = name === "time" ? "time (s)" : name;
      select.appendChild(option);
    }
  }
  $("plot-y").value = "state.y_m";
}

function fieldIndex(name) {  // "state.y_m" -> ["state", column of the row]
  const [source, field] = name.split(".");
  return [source, 1 + studio.plotFields[source].indexOf(field)];
}

function addPlot(y, x) {
  const box = document.createElement("div");
  box.className = "plot";
  const title = document.createElement("div");
  title.className = "plot-title";
  title.textContent = `${y} against ${x} `;
  const remove = document.createElement("button");
  remove.type = "button"; remove.textContent = "×";
  const canvas = document.createElement("canvas");
  canvas.width = 360; canvas.height = 150;
  const plot = { x, y, points: [], canvas, dirty: true };
  remove.onclick = () => { studio.plots.splice(studio.plots.indexOf(plot), 1); box.remove(); };
  title.appendChild(remove);
  box.append(title, canvas);
  $("plots").appendChild(box);
  studio.plots.push(plot);
  return plot;
}
$("add-plot").onclick = () => addPlot($("plot-y").value, $("plot-x").value);
studio.addPlot = addPlot;

function onSamples(message) {
  // Both sources in stamp order, so a field plotted against the other source's field pairs
  // with that source's newest sample at or before its stamp.
  const rows = [...message.state.map((row) => ["state", row]), ...message.truth.map((row) => ["truth", row])];
  rows.sort((a, b) => a[1][0] - b[1][0]);
  const plots = studio.plots.map((plot) => ({ plot, y: fieldIndex(plot.y), x: plot.x === "time" ? null : fieldIndex(plot.x) }));
  for (const [source, row] of rows) {
    studio.latestRow[source] = row;
    for (const { plot, y, x } of plots) {
      if (y[0] !== source) continue;
      const yValue = row[y[1]];
      let xValue;
      if (x === null) xValue = row[0] / 1e9;
      else if (x[0] === source) xValue = row[x[1]];
      else xValue = studio.latestRow[x[0]] ? studio.latestRow[x[0]][x[1]] : null;
      if (yValue === null || xValue === null || xValue === undefined) continue;
      plot.points.push([row[0], xValue, yValue]);
      if (plot.points.length > PLOT_POINTS) plot.points.shift();
      plot.dirty = true;
    }
  }
  studio.samplesDropped = message.dropped;
  if (plots.length) markDirty();
}

function drawLines(canvas, series, { xLabel = "", yLabel = "", path = null } = {}) {
  // series: [{points: [[x, y]], colour}]; equal axes when a path is given (a top view).
  const context = canvas.getContext("2d");
  const { width, height } = canvas, margin = 28;
  context.clearRect(0, 0, width, height);
  const all = series.flatMap((s) => s.points).concat(path || []);
  if (!all.length) return;
  let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (const [x, y] of all) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
  if (x1 - x0 < 1e-9) { x0 -= 0.5; x1 += 0.5; }
  if (y1 - y0 < 1e-9) { y0 -= 0.5; y1 += 0.5; }
  let sx = (width - 2 * margin) / (x1 - x0), sy = (height - 2 * margin) / (y1 - y0);
  if (path) { sx = sy = Math.min(sx, sy); }
  const px = (x, y) => [margin + (x - x0) * sx, height - margin - (y - y0) * sy];
  context.strokeStyle = "#bbb"; context.lineWidth = 1;
  context.strokeRect(margin, margin, width - 2 * margin, height - 2 * margin);
  context.fillStyle = "#555"; context.font = "10px sans-serif";
  context.fillText(`${y1.toPrecision(3)}`, 2, margin + 4);
  context.fillText(`${y0.toPrecision(3)}`, 2, height - margin);
  context.fillText(`${x0.toPrecision(3)}`, margin, height - 8);
  context.fillText(`${x1.toPrecision(3)}`, width - margin - 30, height - 8);
  context.fillText(`${xLabel}`, width / 2 - 20, height - 8);
  context.fillText(`${yLabel}`, margin + 4, margin - 6);
  if (path) {
    context.strokeStyle = "#999"; context.setLineDash([5, 4]); context.beginPath();
    path.forEach(([x, y], i) => { const [a, b] = px(x, y); if (i) context.lineTo(a, b); else context.moveTo(a, b); });
    context.stroke(); context.setLineDash([]);
  }
  for (const { points, colour } of series) {
    context.strokeStyle = colour; context.lineWidth = 1.5; context.beginPath();
    let pen = false;
    for (const [x, y] of points) {
      if (x === null || y === null) { pen = false; continue; }
      const [a, b] = px(x, y);
      if (pen) context.lineTo(a, b); else context.moveTo(a, b);
      pen = true;
    }
    context.stroke();
  }
}

function drawPlots() {
  for (const plot of studio.plots) {
    if (!plot.dirty) continue;
    plot.dirty = false;
    drawLines(plot.canvas, [{ points: plot.points.map(([, x, y]) => [x, y]), colour: PLOT_COLOURS[0] }],
              { xLabel: plot.x, yLabel: plot.y });
  }
}

// --- runs: record (download), play, compare ---------------------------------------------------
function showRuns() {
  const body = $("runs").querySelector("tbody");
  body.textContent = "";
  for (const run of studio.runs) {
    const row = document.createElement("tr");
    row.id = `run-${run.run}`;
    const cell = (text) => { const td = document.createElement("td"); td.textContent = text; row.appendChild(td); return td; };
    cell(String(run.run));
    cell(run.duration_s === null ? "…" : run.duration_s.toFixed(1));
    cell(run.played_from ? `play of ${run.played_from}` : "person");
    const record = cell(run.downloadable ? "" : run.status + (run.reason ? `: ${run.reason}` : ""));
    if (run.downloadable) {
      const link = document.createElement("a");
      link.href = `/runs/${run.run}.mcap?token=${encodeURIComponent(token)}`;
      link.id = `download-run-${run.run}`;
      link.textContent = "bag (.mcap)";
      link.setAttribute("download", `studio_run_${run.run}.mcap`);
      record.appendChild(link);
    }
    const actions = cell("");
    const box = cell("");
    if (run.status === "ready") {
      const play = document.createElement("button");
      play.type = "button"; play.textContent = "Play"; play.id = `play-run-${run.run}`;
      play.onclick = () => { studio.held = null; send({ type: "play_run", run: run.run }); };
      actions.appendChild(play);
      const check = document.createElement("input");
      check.type = "checkbox"; check.id = `compare-run-${run.run}`;
      check.checked = studio.compareChecked.has(run.run);
      check.onchange = () => { if (check.checked) studio.compareChecked.add(run.run); else studio.compareChecked.delete(run.run); };
      box.appendChild(check);
    }
    body.appendChild(row);
  }
  const select = $("compare-variable");
  if (!select.options.length) {
    for (const name of ["lateral_m", "s_m", "heading_error_rad", "alpha_translation", "alpha_rotation", "normal_input",
                        "speed_mps", "orientation_error_rad", "torque_input", "turn_rate_rad_s", "front_wheel_angle_rad", "mode"]) {
      const option = document.createElement("option");
      option.value = name; option.textContent = name;
      select.appendChild(option);
    }
  }
}
$("compare").onclick = () => {
  send({ type: "compare_runs", runs: [...studio.compareChecked].sort((a, b) => a - b), variable: $("compare-variable").value });
};

function onRunAnswer(message) {
  studio.results.push(message);
  const line = $("run-result");
  line.className = message.successful ? "" : "refused";
  if (!message.successful) { line.textContent = `refused: ${message.reason}`; return; }
  if (message.type === "play_result") {
    line.textContent = `playing run ${message.played} as run ${message.run} (${message.inputs} inputs)`;
    studio.trail = [];
    return;
  }
  line.textContent = `runs ${message.runs.join(", ")} compared`;
  studio.comparison = message;
  const table = document.createElement("table");
  table.id = "compare-table";
  const head = document.createElement("tr");
  for (const text of message.header) { const th = document.createElement("th"); th.textContent = text; head.appendChild(th); }
  table.appendChild(head);
  for (const cells of message.rows) {
    const row = document.createElement("tr");
    for (const text of cells) { const td = document.createElement("td"); td.textContent = text; row.appendChild(td); }
    table.appendChild(row);
  }
  $("compare-table-box").textContent = "";
  $("compare-table-box").appendChild(table);
  const colour = (i) => PLOT_COLOURS[i % PLOT_COLOURS.length];
  const overlays = message.overlays;
  $("compare-view").hidden = false; $("compare-plot").hidden = false;
  drawLines($("compare-view"), overlays.map((o, i) => ({ points: o.x_m.map((x, k) => [x, o.y_m[k]]), colour: colour(i) })),
            { xLabel: "x (m)", yLabel: "trajectories: " + overlays.map((o, i) => `run ${o.run} ${["blue", "red", "green", "purple", "orange", "black"][i % 6]}`).join(", "), path: message.path });
  drawLines($("compare-plot"), overlays.map((o, i) => ({ points: o.time_s.map((t, k) => [t, o.values[k]]), colour: colour(i) })),
            { xLabel: "t from the run's first state (s)", yLabel: message.variable });
}

connect();
