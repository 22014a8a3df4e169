// mtrc tablet page: five screens as tabs, the interlock, the touch area, the 3D view panel.
// Plain ES modules, no build step. The server decides everything: the page sends raw touches,
// button presses and heartbeats, and shows the `state` it gets back (<= 30 Hz).
//
// Every button acts on its own pointer events (press.js), never on `click`, so that a second
// finger works while one holds the interlock. The interlock button, the status chips and the
// message line show what the server says, not what the page hopes (docs/protocol.md "The page").

import { AxesScreen } from "./axes.js";
import { loadPxPerMm, setupCalibration } from "./calibration.js";
import { Connection } from "./connection.js";
import { InterlockButton } from "./interlock.js";
import { Overlay } from "./overlay.js";
import { onPress } from "./press.js";
import { SceneControl } from "./scene.js";
import { SpeedControl } from "./speed.js";
import { Touchpad } from "./touchpad.js";
import { ViewerPanel } from "./viewer.js";
import { errorSentence, ikSentence, sentence } from "./words.js";

const $ = (sel) => document.querySelector(sel);
const MODES = ["synergy_absolute", "synergy_relative", "fingertips", "axes", "arm"];
const TOUCH_MODES = new Set(["synergy_absolute", "synergy_relative", "fingertips"]);
const STEP_M = 0.01;
const JOG_FRACTIONS = [0.1, 0.25, 0.5, 1];
const MESSAGE_MS = 12000;

const store = {
  get(key, fallback) {
    try { const v = localStorage.getItem(`mtrc.${key}`); return v === null ? fallback : v; } catch { return fallback; }
  },
  set(key, value) { try { localStorage.setItem(`mtrc.${key}`, value); } catch { /* blocked */ } },
};

const token = new URLSearchParams(location.search).get("token") || "";
let mode = MODES.includes(store.get("mode")) ? store.get("mode") : "synergy_absolute";
let synergy = store.get("synergy", "g1");
let jog = JOG_FRACTIONS.includes(Number(store.get("jog"))) ? Number(store.get("jog")) : 0.25;
let pxPerMm = loadPxPerMm();
let lastState = null;
let firstState = true;
let messageTimer = 0;

// --- parts -----------------------------------------------------------------------------------

const touchpadEl = $("#touchpad");
const conn = new Connection(token, () => ({
  ...touchpad.size(),
  px_per_mm: Math.round(pxPerMm * 1000) / 1000,
  dpr: Math.min(16, Math.max(0.1, window.devicePixelRatio || 1)),
}));
const send = (message) => conn.send(message);
const touchpad = new Touchpad(touchpadEl, (events) => send({ type: "pointers", events }));
const overlay = new Overlay($("#overlay"));
const interlock = new InterlockButton($("#interlock"), send);
const axes = new AxesScreen($("#axes-grid"), (message) => command(message), () => jog);
const speed = new SpeedControl($("#speed-scale"), $("#speed-value"), (message) => command(message));
const scene = new SceneControl($("#scene-panel"), $("#scene-reset"), $("#scene-detail"), (message) => command(message));
const viewer = new ViewerPanel($("#viewer"), $("#viewer-frame"), $("#viewer-off"), $("#btn-viewer"), store);

/** Send a message only the controller may send, or explain why not. */
function command(message) {
  if (conn.role !== "controller") {
    say("This page only watches the robot: press Control to drive it.", "warn");
    return false;
  }
  return send(message);
}

/** Show `text` in the message line (`level`: info, warn or bad). */
function say(text, level = "bad") {
  const el = $("#message");
  el.textContent = text;
  el.dataset.level = level;
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => { el.textContent = ""; }, MESSAGE_MS);
}

/** Once the server's interlock is on again, a message that says it is off or dropped (a refused
 * command, gestures not applied, a drop) is no longer true: it goes. */
function forgetInterlockOff() {
  const el = $("#message");
  if (/interlock (is off|is not engaged|dropped)/i.test(el.textContent)) {
    el.textContent = "";
    clearTimeout(messageTimer);
  }
}

// --- screens ---------------------------------------------------------------------------------

function setMode(next, tell = true) {
  mode = next;
  store.set("mode", next);
  for (const tab of document.querySelectorAll("#tabs button")) {
    tab.setAttribute("aria-selected", String(tab.dataset.mode === next));
  }
  for (const panel of document.querySelectorAll("#side .panel")) {
    if (panel.classList.contains("always")) continue;
    panel.hidden = !panel.dataset.for.split(" ").includes(next);
  }
  document.body.dataset.mode = next;
  touchpadEl.hidden = !TOUCH_MODES.has(next);
  $("#axes-screen").hidden = next !== "axes";
  $("#arm-screen").hidden = next !== "arm";
  if (!TOUCH_MODES.has(next)) touchpad.cancelAll();
  if (next !== "axes") zeroBar.hidden = true;
  if (next === "axes" && lastState) axes.update(lastState.joints);
  if (tell && conn.role === "controller") send({ type: "mode", mode: next });
}

for (const tab of document.querySelectorAll("#tabs button")) onPress(tab, () => setMode(tab.dataset.mode));

/** A row of choice buttons in `group`; `chosen(value)` on a press; returns `mark(value)`. */
function choices(group, values, label, chosen) {
  group.replaceChildren();
  const buttons = values.map((value) => {
    const button = document.createElement("button");
    button.type = "button";
    button.textContent = label(value);
    button.dataset.value = String(value);
    button.setAttribute("role", "radio");
    onPress(button, () => chosen(value));
    group.append(button);
    return button;
  });
  return (value) => {
    for (const b of buttons) b.setAttribute("aria-checked", String(b.dataset.value === String(value)));
  };
}

// synergy screens
let markSynergy = () => {};
function chooseSynergy(name) {
  synergy = name;
  store.set("synergy", name);
  markSynergy(name);
  command({ type: "synergy", name });
}
for (const button of document.querySelectorAll("[data-preset]")) {
  onPress(button, () => command({ type: "amplitudes", preset: button.dataset.preset }));
}

// fingertip plane and arm steps
const vector = (text) => text.split(",").map(Number);
for (const button of document.querySelectorAll("[data-plane]")) {
  onPress(button, () => command({ type: "plane", offset: vector(button.dataset.plane) }));
}
for (const button of document.querySelectorAll("[data-step]")) {
  onPress(button, () => command({ type: "arm", step: vector(button.dataset.step).map((v) => Math.sign(v) * STEP_M) }));
}
onPress($("#arm-home"), () => command({ type: "arm", home: true }));

// axes: Stop, All Zero with an inline confirmation (a modal dialog would make the interlock
// button inert and so release it), the jog speed of + and -
onPress($("#axes-stop"), () => command({ type: "stop" }));
const zeroBar = $("#zero-confirm-bar");
let zeroTimer = 0;
onPress($("#axes-zero"), () => {
  zeroBar.hidden = false;
  clearTimeout(zeroTimer);
  zeroTimer = setTimeout(() => { zeroBar.hidden = true; }, 10000);
});
onPress($("#zero-cancel"), () => { zeroBar.hidden = true; });
onPress($("#zero-confirm"), () => {
  zeroBar.hidden = true;
  command({ type: "all_zero", confirm: true });
});
const markJog = choices($("#jog"), JOG_FRACTIONS, (f) => `${f * 100} %`, (f) => {
  jog = f;
  store.set("jog", String(f));
  markJog(f);
});
markJog(jog);

// --- tools -------------------------------------------------------------------------------------

const controlButton = $("#btn-control");
onPress(controlButton, () => conn.control(conn.role !== "controller"));
onPress($("#btn-viewer"), () => viewer.toggle());

// Full screen (browsers allow it only on a user gesture: a touch's pointerup is one) also keeps
// the screen awake; the button shows whether the page is in full screen.
const fullscreenButton = $("#btn-fullscreen");
onPress(fullscreenButton, () => {
  const el = document.documentElement;
  keepAwake();
  if (document.fullscreenElement || document.webkitFullscreenElement) {
    (document.exitFullscreen || document.webkitExitFullscreen).call(document);
  } else if (el.requestFullscreen) el.requestFullscreen().catch(() => say("Full screen is not allowed here.", "warn"));
  else if (el.webkitRequestFullscreen) el.webkitRequestFullscreen();
  else say("This browser has no full screen for pages (add the page to the home screen).", "warn");
});
for (const name of ["fullscreenchange", "webkitfullscreenchange"]) {
  document.addEventListener(name, () => {
    const on = Boolean(document.fullscreenElement || document.webkitFullscreenElement);
    fullscreenButton.setAttribute("aria-pressed", String(on));
  });
}

setupCalibration($("#calibrate-dialog"), $("#btn-calibrate"), (value) => {
  pxPerMm = value;
  conn.hello();
});

// Screen wake lock (secure pages only: https, or http://localhost / 127.0.0.1): asked for on a
// user gesture (the interlock's press, the Full button), and again whenever the page becomes
// visible once it was asked for (browsers release it while the page is hidden). Its state is
// the status line's data-wake-lock: "off" (never asked for), "pending", "held", "released"
// (let go by the browser), "refused" (the browser said no) or "unavailable" (no Wake Lock API
// here); a chip says "screen may sleep" when it was asked for and is not held.
let wakeLock = null;
let wakeWanted = false;
let wakeState = "off";
function setWake(state) {
  wakeState = state;
  $("#status").dataset.wakeLock = state;
  renderStatus();
}
async function keepAwake() {
  wakeWanted = true;
  if (!("wakeLock" in navigator)) { setWake("unavailable"); return; }
  if (document.hidden || wakeLock || wakeState === "pending") return;
  setWake("pending");
  try {
    const sentinel = await navigator.wakeLock.request("screen");
    wakeLock = sentinel;
    sentinel.addEventListener("release", () => {
      if (wakeLock === sentinel) wakeLock = null;
      setWake("released");
    });
    setWake("held");
  } catch {
    setWake("refused");
  }
}
interlock.addEventListener("engage", () => { keepAwake(); viewer.held(true); });
interlock.addEventListener("release", () => { axes.stopMoving(); viewer.held(false); });
interlock.addEventListener("state", (e) => {
  if (e.detail === "dropped") {
    say("The interlock dropped and the robot stopped (the page or its connection was late). Lift your finger and press again.");
  }
  renderStatus();
});
document.addEventListener("visibilitychange", () => {
  if (document.hidden) { touchpad.cancelAll(); axes.stopMoving(); } else if (wakeWanted) keepAwake();
});

let resizeTimer = 0;
new ResizeObserver(() => { clearTimeout(resizeTimer); resizeTimer = setTimeout(() => conn.hello(), 150); }).observe(touchpadEl);

// --- server messages -----------------------------------------------------------------------

conn.addEventListener("welcome", (e) => {
  const w = e.detail;
  if (!w.synergies.includes(synergy)) synergy = w.synergies[0] || "g1";
  markSynergy = choices($("#synergy-select"), w.synergies, (name) => name, chooseSynergy);
  markSynergy(synergy);
  axes.build(w.joints);
  viewer.setUrl(w.viewer_url);
  firstState = true;
});

conn.addEventListener("role", () => {
  const controller = conn.role === "controller";
  controlButton.setAttribute("aria-pressed", String(controller));
  controlButton.textContent = controller ? "Give up control" : "Take control";
  speed.setEnabled(controller);
  interlock.setController(controller, conn.state === "open" ? "watching only" : "not connected");
  if (controller) {
    controlRetries = 0;
    send({ type: "mode", mode });
    if (synergy) send({ type: "synergy", name: synergy });
  }
  renderStatus();
});

conn.addEventListener("state", (e) => {
  const before = firstState ? null : lastState;
  lastState = e.detail;
  firstState = false;
  interlock.serverState(Boolean(lastState.interlock), lastState.ack_t);
  showReadouts(lastState);
  if (mode === "axes") axes.update(lastState.joints);
  speed.update(lastState.speed_scale);
  scene.update(lastState.scene);
  const tips = lastState.fingertips || [];
  overlay.track(tips);
  if (touchpad.down.size === 0) touchpad.forgetLifted(new Set(tips.map((f) => overlay.pointerOf(f))));
  if (before) tellNews(before, lastState);
  if (!before || before.interlock !== lastState.interlock || before.robot !== lastState.robot) renderStatus();
});

/** The read-outs show what the robot does: "not applied" while the interlock is off. */
function showReadouts(state) {
  const amps = state.amplitudes || [];
  for (const span of document.querySelectorAll("[data-amp]")) {
    const v = amps[Number(span.dataset.amp)];
    span.textContent = typeof v === "number" ? v.toFixed(1) : "–";
  }
  const applied = state.interlock ? "" : "not applied: interlock off";
  $("[data-applied]").textContent = applied;
  const palm = state.palm;
  const where = palm ? palm.map((v) => `${(v * 100).toFixed(1)}`).join(", ") + " cm" : "–";
  $("#palm-readout").textContent = palm && applied ? `${where} (${applied})` : where;
}

/** IK failures and the server's notices (clipping, not applied) as sentences, once each. */
function tellNews(before, state) {
  const ik = state.ik;
  const old = before.ik;
  if (ik && !ik.ok && (!old || old.ok || old.ms !== ik.ms || old.error_code !== ik.error_code)) {
    say(ikSentence(ik));
  }
  const notice = state.notice;
  if (notice && (!before.notice || before.notice.n !== notice.n)) say(sentence(notice.detail), "warn");
  if (state.robot !== before.robot && state.robot === "lost") {
    say(sentence(state.robot_detail || "The robot stopped answering: it is stopped until it is back."));
  }
  if (state.interlock) forgetInterlockOff(); // last: also a notice that came in this frame
}

let controlRetries = 0;
conn.addEventListener("error", (e) => {
  const err = e.detail;
  say(errorSentence(err), err.code === "not_controller" || err.ref === "control" ? "warn" : "bad");
  // The lease is kept a few seconds for a page that lost its connection: ask again then.
  if (err.ref === "control" && /try again/.test(err.detail) && controlRetries < 8) {
    controlRetries += 1;
    setTimeout(() => { if (conn.wantControl && conn.role !== "controller") conn.control(true); }, 2000);
  }
});
conn.addEventListener("status", () => {
  if (conn.state !== "open") { touchpad.cancelAll(); interlock.setController(false, "not connected"); }
  else interlock.setController(conn.role === "controller", "watching only");
  if (conn.state === "refused") {
    say("This page's pairing token is no longer valid (the server restarted): scan the QR code again.");
  }
  renderStatus();
});

// --- status chips: connection, role, robot, interlock, latency; always wholly visible --------

function chip(id, text, level, title = "") {
  const el = document.getElementById(id);
  if (el.textContent !== text) el.textContent = text;
  el.dataset.level = level;
  el.title = title;
}

function renderStatus() {
  const open = conn.state === "open";
  const connection = {
    open: ["connected", "ok"],
    connecting: conn.retries > 0 ? ["disconnected: reconnecting…", "bad"] : ["connecting…", "wait"],
    closed: ["disconnected: reconnecting…", "bad"],
    refused: ["pairing token no longer valid: scan the QR code again", "bad"],
  }[conn.state] || [conn.state, "wait"];
  chip("status-connection", ...connection);
  const controller = conn.role === "controller";
  chip("status-role", open ? (controller ? "in control" : "watching only") : "–", open ? (controller ? "ok" : "warn") : "wait",
    controller ? "this page drives the robot" : "another page drives the robot, or none: press Control");
  const robot = lastState && open ? lastState.robot : null;
  const robotWords = { ok: ["robot ok", "ok"], initializing: ["robot starting", "wait"], lost: ["robot lost", "bad"] };
  chip("status-robot", ...(robotWords[robot] || ["robot –", "wait"]), (lastState && lastState.robot_detail) || "");
  let lock;
  if (!open || !lastState) lock = ["interlock –", "wait"];
  else if (!controller) lock = lastState.interlock ? ["robot interlock on", "ok"] : ["robot interlock off", "wait"];
  else lock = {
    engaged: ["interlock engaged", "ok"],
    dropped: ["interlock dropped: lift, press again", "bad"],
    off: [interlock.engaged ? "interlock engaging…" : "interlock off", "wait"],
  }[interlock.state] || ["interlock off", "wait"];
  chip("status-interlock", ...lock);
  const ms = conn.latencyMs;
  const latency = open && ms !== null ? [`${ms.toFixed(0)} ms`, ms <= 100 ? "ok" : ms <= 250 ? "warn" : "bad"] : ["– ms", "wait"];
  chip("status-latency", ...latency, "round trip of the latest heartbeat");
  const wake = $("#status-wake");
  wake.hidden = !(wakeWanted && wakeState !== "held" && wakeState !== "pending");
  const bad = connection[1] === "bad" || (lastState && open && lastState.robot !== "ok");
  $("#status").classList.toggle("bad", Boolean(bad));
}

// --- one loop per animation frame: heartbeats, touches, overlay ------------------------------

let lastStatus = 0;
function frame(now) {
  interlock.beat(now);
  touchpad.flush(conn.buffered() > 32768);
  if (TOUCH_MODES.has(mode)) overlay.draw(mode, touchpad.last, lastState);
  if (now - lastStatus > 250) { renderStatus(); lastStatus = now; }
  requestAnimationFrame(frame);
}

setMode(mode, false);
conn.open();
requestAnimationFrame(frame);

// For scripts and browser tests: read-only views of the page's state.
window.mtrc = {
  get state() { return lastState; },
  get role() { return conn.role; },
  get mode() { return mode; },
  get latencyMs() { return conn.latencyMs; },
  get connection() { return conn.state; },
  get wakeLock() { return wakeState; },
  get interlock() { return interlock.state; },
  // for web/task.js (user studies): a trial's screen and settings, as the operator's own
  // tab press and messages would set them (so the session's log records them)
  showScreen(next) { setMode(next); },
  send(message) { return send(message); },
};
