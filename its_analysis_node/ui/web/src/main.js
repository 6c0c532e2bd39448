// The ITS interaction page: the experiments side by side, pulled and pinned with the mouse as
// the thesis does (4.2.1 live, 4.2.2 paused, 4.2.3 synchronized), with its control panel.
// It talks to the ITS bridge node over the Foxglove WebSocket protocol.

import { Connection } from "./connection.js";
import { View } from "./view.js";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const token = params.get("token"); // a bridge listening beyond loopback wants it (gate.py)
const wsBase = params.get("ws") || `ws://${location.hostname}:${Number(location.port) + 1}`;
const wsUrl = token ? `${wsBase}/?token=${encodeURIComponent(token)}` : wsBase;

const view = new View($("view"));
const connection = new Connection(wsUrl);
const latest = { view: new Map(), histogram: new Map() }; // experiment -> raw message, undrawn
const experimentOf = new Map(); // per-frame topic of the scene shown -> its experiment
let pulled = 0; // the sequence of the last reply of /its/ui/frames
const PARAMETERS_RETRY_MS = 1000; // between two asks for the parameters the bridge refused
let pulling = false; // a request for frames is in flight
let pullSent = 0; // [ms] when it was sent
const histograms = new Map(); // experiment -> decoded histogram last drawn
let topology = null;
let colliders = [];
let dragging = null; // {experiment, vertex, plane}
let pendingTarget = null;
let sentThisFrame = false;
let forceKind = "total";
const probes = []; // drag targets sent, awaiting the first frame that shows them

// What the tests (and the latency benchmark) read of the page.
const hooks = {
  ready: false,
  received: 0, // view messages received
  disconnects: 0, // connections lost (each made again by itself)
  connections: () => connection.opened, // connections opened: the first, then each made again
  rendered: 0, // view messages drawn
  renderedFrames: 0, // animation frames that drew something new
  draws: 0, // times the canvas was drawn (new data, the camera, a setting, the window)
  latency: [], // [ms] from a drag target sent to the first frame that carries it
  sent: [], // every drag target sent: {target, wall [ms since the epoch]} (the latency benchmark)
  pending: () => probes.length + (pendingTarget ? 1 : 0), // targets not yet seen in a frame
  experiments: () => view.experiments.map((e) => e.name),
  vertexScreen: (name, vertex) => view.project(view.experiment(name).world(vertex)),
  pickAt: (x, y) => {
    const hit = view.pick(x, y);
    return hit ? { experiment: hit.experiment.name, vertex: hit.vertex } : null;
  },
  shownFrame: (name) => Number(view.experiment(name)?.state?.frame ?? -1),
  paused: () => isPaused(),
  message: () => $("message").textContent,
  pointRadius: () => view.display.pointRadius,
  camera: () => [...view.camera.position.toArray(), ...view.controls.target.toArray()],
  // a service call or a raw client message as any browser could send it (the bad-input tests)
  call: (name, request) => connection.call(name, request).catch((error) => ({ failure: error.message })),
  publishRaw: (topic, text) => connection.publishText(topic, "geometry_msgs/msg/PointStamped", text),
};
window.its = hooks;

function say(text, error = false) {
  const box = $("message");
  box.textContent = text;
  box.className = error ? "error" : "";
}

async function call(name, request = {}) {
  try {
    const reply = await connection.call(name, request);
    say(reply.message ?? "done", reply.success === false);
    return reply;
  } catch (error) {
    say(`${name}: ${error.message}`, true);
    return { success: false, message: error.message };
  }
}

function isPaused() {
  return view.experiments.length > 0 && view.experiments.every((e) => e.state && e.state.paused);
}

// -- incoming -------------------------------------------------------------------------------

connection.onOpen = async () => {
  $("connection").textContent = "";
  pulled = 0; // the frames' numbering is the bridge's: a bridge started again counts from 0
  connection.listen("/its/topology", (data) => setTopology(connection.decode("/its/topology", data)));
  connection.listen("/its/colliders", (data) => {
    colliders = connection.decode("/its/colliders", data).colliders;
    for (const e of view.experiments) e.setColliders(colliders, view.display.colliders);
    redraw = true;
  });
  // a client that falls behind loses its oldest messages: ask again until the scene is here
  const retry = setInterval(() => {
    if (topology) clearInterval(retry);
    else connection.resubscribe("/its/topology");
  }, 2000);
  await waitForServices();
  loadParameters();
  loadScenes();
};
connection.onClose = (reason, retryInMs) => {
  hooks.disconnects++;
  $("connection").textContent = `disconnected (${reason}); connecting again in ${(retryInMs / 1000).toFixed(1)} s`;
};

// A connection that stops answering (a network cut off keeps the socket open, silent) is given
// up and made again: a request for frames is answered within the bridge's PULL_WAIT (1 s).
const STALL_MS = 4000;
setInterval(() => {
  if (pulling && connection.open && performance.now() - pullSent > STALL_MS) {
    connection.drop(`no answer for ${STALL_MS / 1000} s`);
  }
}, 500);

async function waitForServices() {
  for (let i = 0; i < 100 && !connection.services.has("/its/ui/parameters"); i++) {
    await new Promise((r) => setTimeout(r, 50));
  }
}

function sameScene(a, b) {
  if (!a || a.vertexCount !== b.vertexCount || a.experiments.join() !== b.experiments.join()) return false;
  if (a.offsets.join() !== b.offsets.join() || a.triangles.length !== b.triangles.length) return false;
  return a.triangles.every((t, i) => t === b.triangles[i]) && a.rest.every((x, i) => x === b.rest[i]);
}

function setTopology(msg) {
  const next = {
    vertexCount: msg.vertex_count,
    triangles: Uint32Array.from(msg.triangles),
    edges: Uint32Array.from(msg.edges),
    rest: Float32Array.from(msg.rest_positions),
    experiments: msg.experiments,
    offsets: Array.from(msg.experiment_offsets),
    worldMin: Array.from(msg.world_min),
    worldMax: Array.from(msg.world_max),
  };
  if (sameScene(topology, next)) return; // a reset sends the scene again: keep the view as it is
  topology = next;
  view.setTopology(topology);
  redraw = true;
  $("radius").value = Math.log10((10 * view.display.pointRadius) / view.display.extent).toFixed(2);
  for (const e of view.experiments) e.setColliders(colliders, view.display.colliders);
  latest.view.clear();
  latest.histogram.clear();
  histograms.clear();
  dragging = null;
  experimentOf.clear();
  for (const name of msg.experiments) {
    experimentOf.set(`/its/experiments/${name}/view`, name);
    experimentOf.set(`/its/experiments/${name}/histogram`, name);
  }
}

// Frames are pulled, not pushed: one request in flight, sent once per animation frame, answered
// with the newest view and histogram of each experiment that changed since the last reply (or
// after a wait for one). A page that draws slower than the simulation publishes is then shown
// the newest frame, never a queue of old ones waiting in the socket.
async function pull() {
  pulling = true;
  pullSent = performance.now();
  try {
    const reply = Connection.unpackFrames(await connection.callBinary("/its/ui/frames", { after: pulled }));
    const at = performance.now();
    pulled = reply.sequence;
    for (const { topic, data } of reply.messages) {
      const name = experimentOf.get(topic);
      if (!name || !connection.channels.has(topic)) continue; // not of the scene shown
      if (topic.endsWith("/view")) onView(name, data, at);
      else latest.histogram.set(name, data);
    }
  } catch (error) {
    if (connection.open) say(`frames: ${error.message}`, true);
  } finally {
    pulling = false;
  }
}

function onView(name, data, at) {
  hooks.received++;
  latest.view.set(name, data);
  if (dragging && name === dragging.experiment.name) {
    if (probes.length) measure(connection.decode(`/its/experiments/${name}/view`, data), at);
    sentThisFrame = false; // the simulation has taken a frame: the next target may go
    flushTarget();
  }
}

function measure(state, at) {
  const t = state.drag_target;
  const k = probes.findIndex(
    (p) => Math.abs(p.target[0] - t[0]) + Math.abs(p.target[1] - t[1]) + Math.abs(p.target[2] - t[2]) < 1e-9
  );
  if (k >= 0) {
    hooks.latency.push(at - probes[k].sent);
    probes.splice(0, k + 1);
  }
}

// -- drawing: only the newest message of each topic --------------------------------------------

// Draw only when something new is to be seen: a frame, the camera moved, a setting or the
// window changed. With software rendering (no GPU) a frame drawn for nothing takes the cores
// the simulation and the bridges need.
let redraw = true;
view.controls.addEventListener("change", () => (redraw = true));
window.addEventListener("resize", () => (redraw = true));
for (const kind of ["input", "change", "click", "pointerdown", "pointerup", "keydown"]) {
  document.addEventListener(kind, () => (redraw = true), true);
}

function animate() {
  requestAnimationFrame(animate);
  if (!pulling && topology && connection.services.has("/its/ui/frames")) pull();
  let drew = false;
  for (const [name, data] of latest.histogram) {
    const h = connection.decode(`/its/experiments/${name}/histogram`, data);
    histograms.set(name, h);
    forceKind = ["membrane", "bending", "total"][h.force] ?? "total";
    view.experiment(name)?.setSegments(h.vertex_segments, h.counts.length);
    redraw = true;
  }
  latest.histogram.clear();
  for (const [name, data] of latest.view) {
    const e = view.experiment(name);
    if (!e) continue;
    e.setState(connection.decode(`/its/experiments/${name}/view`, data), view.display, forceKind);
    hooks.rendered++;
    drew = true;
  }
  latest.view.clear();
  if (drew) {
    hooks.renderedFrames++;
    showStatus();
    hooks.ready = true;
  }
  if (drew || redraw) {
    redraw = false;
    view.render();
    hooks.draws++;
  }
}
requestAnimationFrame(animate);

function showStatus() {
  const lines = view.experiments.map((e) => {
    const s = e.state;
    if (!s) return `${e.name}: no frame yet`;
    const flags = [s.paused ? "paused" : "running"];
    if (s.diverged) flags.push("DIVERGED");
    if (!s.cg_converged) flags.push("CG not converged");
    return (
      `${e.name.padEnd(16)} frame ${String(Number(s.frame)).padStart(6)}  t ${s.sim_time.toFixed(3)} s  ` +
      `step ${s.time_step.toPrecision(3)} of ${s.requested_time_step.toPrecision(3)} s  ` +
      `CG ${String(s.cg_iterations).padStart(4)}  ${flags.join(", ")}`
    );
  });
  $("status").textContent = lines.join("\n");
  const h = histograms.get(view.experiments[0]?.name);
  if (h) {
    $("histogram-range").textContent =
      `range ${h.minimum.toPrecision(4)} .. ${h.maximum.toPrecision(4)} N, ${h.counts.length} segments (blue weak, red strong)`;
  }
}

// -- the mouse: pull while running, pin while paused ---------------------------------------------

const canvas = $("view");
// capture on the parent, so that a press on a control point reaches us before the orbit controls
canvas.parentElement.addEventListener(
  "pointerdown",
  (event) => {
    if (event.button !== 0 || !topology) return;
    const hit = view.pick(event.clientX, event.clientY);
    if (!hit) return;
    view.controls.enabled = false;
    canvas.setPointerCapture(event.pointerId);
    if (isPaused()) {
      togglePin(hit).finally(() => (view.controls.enabled = true));
      return;
    }
    grab(hit);
  },
  { capture: true }
);

canvas.addEventListener("pointermove", (event) => {
  if (!dragging) return;
  const point = view.onPlane(event.clientX, event.clientY, dragging.plane);
  if (!point) return;
  const target = point.sub(dragging.experiment.offset); // into the experiment's own frame
  queueTarget([target.x, target.y, target.z]);
});

canvas.addEventListener("pointerup", () => release());
canvas.addEventListener("pointercancel", () => release());

async function grab(hit) {
  const e = hit.experiment;
  const p = e.world(hit.vertex);
  dragging = { experiment: e, vertex: hit.vertex, plane: view.dragPlane(p), grabbing: true };
  const at = p.clone().sub(e.offset);
  const reply = await call("/its/drag", {
    grab: true,
    vertex: hit.vertex,
    experiment: e.name,
    target: { x: at.x, y: at.y, z: at.z },
    stiffness: 0,
  });
  if (!reply.success) {
    dragging = null;
    view.controls.enabled = true;
    return;
  }
  if (dragging) {
    dragging.grabbing = false;
    flushTarget();
  }
}

async function release() {
  if (!dragging) {
    view.controls.enabled = true;
    return;
  }
  dragging = null;
  pendingTarget = null;
  probes.length = 0;
  view.controls.enabled = true;
  await call("/its/drag", { grab: false });
}

function queueTarget(target) {
  pendingTarget = target;
  if (!sentThisFrame) flushTarget();
}

/** Send the newest target, at most one per frame the simulation publishes. */
function flushTarget() {
  if (!pendingTarget || !dragging || dragging.grabbing) return;
  const [x, y, z] = pendingTarget;
  connection.publish("/its/drag_target", "geometry_msgs/msg/PointStamped", {
    header: { frame_id: dragging.experiment.name },
    point: { x, y, z },
  });
  probes.push({ target: pendingTarget, sent: performance.now() });
  hooks.sent.push({ target: pendingTarget, wall: Date.now() });
  if (hooks.sent.length > 1000) hooks.sent.shift();
  if (probes.length > 100) probes.shift();
  pendingTarget = null;
  sentThisFrame = true;
}

function dofMask() {
  return ($("dof-x").checked ? 1 : 0) | ($("dof-y").checked ? 2 : 0) | ($("dof-z").checked ? 4 : 0);
}

async function togglePin(hit) {
  const pinned = Array.from(hit.experiment.state?.constrained_vertices ?? []);
  if (pinned.includes(hit.vertex)) return call("/its/pin", { vertex: hit.vertex, pin: false });
  const mask = dofMask();
  if (!mask) return say("choose at least one direction to remove", true);
  return call("/its/pin", { vertex: hit.vertex, dof_mask: mask, pin: true });
}

// -- the panel --------------------------------------------------------------------------------

for (const button of document.querySelectorAll("[data-call]")) {
  button.addEventListener("click", () => call(button.dataset.call));
}
$("load").addEventListener("click", () => call("/its/load_scene", { path: $("scene").value }));

async function loadScenes() {
  const reply = await connection.call("/its/ui/scenes").catch(() => ({ scenes: [] }));
  const select = $("scene");
  select.replaceChildren(
    ...reply.scenes.map((s) => Object.assign(document.createElement("option"), { value: s.path, textContent: s.name }))
  );
}

function histogramRequest(reset) {
  return {
    force: Number($("h-force").value),
    mode: Number($("h-mode").value),
    scope: Number($("h-scope").value),
    all_experiments: $("h-all").checked,
    segment_count: Number($("h-segments").value),
    reset_range: reset,
  };
}
$("h-apply").addEventListener("click", () => call("/its/histogram/set", histogramRequest(false)));
$("h-reset").addEventListener("click", () => call("/its/histogram/set", histogramRequest(true)));

async function navigate(command, percent = 0) {
  const reply = await call("/its/cache/navigate", { command, percent });
  if (reply.success) {
    $("cache-status").textContent =
      `${reply.live ? "live" : `frame ${reply.frame}`}; ${reply.frame_count} frames cached`;
    if (!reply.live) $("c-percent").value = reply.percent;
  }
}
for (const button of document.querySelectorAll("[data-navigate]")) {
  button.addEventListener("click", () => navigate(Number(button.dataset.navigate)));
}
$("c-percent").addEventListener("change", (event) => navigate(4, Number(event.target.value)));

for (const [id, key] of [["d-points", "points"], ["d-wireframe", "wireframe"], ["d-arrows", "arrows"], ["d-colliders", "colliders"]]) {
  $(id).addEventListener("change", (event) => {
    view.display[key] = event.target.checked;
    for (const e of view.experiments) {
      e.colliders.visible = view.display.colliders;
      if (e.state) e.setState(e.state, view.display, forceKind);
    }
  });
}
$("radius").addEventListener("input", (event) => {
  view.display.pointRadius = (view.display.extent * 10 ** Number(event.target.value)) / 10;
  for (const e of view.experiments) if (e.state) e.setState(e.state, view.display, forceKind);
});

// Parameters: each with its unit and range from the simulation's descriptors; a value the node
// refuses is shown with the node's reason and the field shows the node's value again.
// A refusal (the simulation's parameter services not yet discovered by the bridge, or busy) is
// shown and the page asks again: the panel is never left empty.
async function loadParameters() {
  const reply = await connection
    .call("/its/ui/parameters")
    .catch((error) => ({ success: false, message: error.message }));
  if (!Array.isArray(reply.parameters)) {
    say(`parameters: ${reply.message}; asking again`, true);
    setTimeout(loadParameters, PARAMETERS_RETRY_MS);
    return;
  }
  $("parameters").replaceChildren(...reply.parameters.map(parameterField));
}

function parameterField(p) {
  const row = document.createElement("div");
  row.className = "parameter";
  row.dataset.name = p.name;
  const label = document.createElement("label");
  label.textContent = p.name + " ";
  if (p.unit) label.append(Object.assign(document.createElement("span"), { className: "unit", textContent: `[${p.unit}]` }));
  row.append(label);
  let read;
  let show;
  if (p.choices.length) {
    const select = document.createElement("select");
    select.append(...p.choices.map((c) => Object.assign(document.createElement("option"), { value: c, textContent: c })));
    read = () => select.value;
    show = (v) => (select.value = v);
    select.addEventListener("change", () => set(p, row, read(), show));
    row.append(select);
  } else if (p.type === "bool") {
    const box = Object.assign(document.createElement("input"), { type: "checkbox" });
    read = () => box.checked;
    show = (v) => (box.checked = v);
    box.addEventListener("change", () => set(p, row, read(), show));
    row.append(box);
  } else if (p.type === "vector") {
    const fields = [0, 1, 2].map(() => Object.assign(document.createElement("input"), { type: "number", step: "any", className: "vector" }));
    read = () => fields.map((f) => Number(f.value));
    show = (v) => fields.forEach((f, i) => (f.value = v[i]));
    for (const f of fields) f.addEventListener("change", () => set(p, row, read(), show));
    row.append(...fields);
  } else {
    const field = Object.assign(document.createElement("input"), { type: "number", step: "any" });
    if (p.minimum !== null) field.min = p.minimum;
    if (p.maximum !== null) field.max = p.maximum;
    read = () => (field.value.trim() === "" ? NaN : Number(field.value));
    show = (v) => (field.value = v);
    field.addEventListener("change", () => set(p, row, read(), show));
    row.append(field);
  }
  show(p.value);
  row.addEventListener("input", () => (row.edits = (row.edits ?? 0) + 1));
  if (p.read_only) for (const input of row.querySelectorAll("input, select")) input.disabled = true;
  row.append(Object.assign(document.createElement("div"), { className: "help", textContent: p.description }));
  return row;
}

async function set(p, row, value, show) {
  const edits = row.edits ?? 0;
  const reply = await call("/its/ui/set_parameter", { name: p.name, value });
  row.classList.toggle("refused", !reply.success);
  // what the node holds now, unless the user has typed on since (a late reply must not undo it)
  if (reply.value !== undefined && (row.edits ?? 0) === edits) show(reply.value);
}

connection.connect();
