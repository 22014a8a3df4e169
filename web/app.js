// mtrc tablet page: five screens as tabs, the interlock, the touch area, the 3D view panel.
// Plain ES modules, no build step. The server decides everything: the page sends raw touches,
// button presses and heartbeats, and shows the `state` it gets back (<= 30 Hz).
//
// Every button acts on its own pointer events (press.js), never on `click`, so that a second
// finger works while one holds the interlock. The interlock button, the status chips and the
// message line show what the server says, not what the page hopes (docs/protocol.md "The page").
//
// What the page knows lives in one state object (state.js: the latest welcome and state, the
// connection, the operator's choices); the screens, joints and synergies come from the
// server's `welcome`; every message is built by messages.js.

import { AxesScreen } from "./axes.js";
import { loadPxPerMm, setupCalibration } from "./calibration.js";
import { Connection } from "./connection.js";
import { InterlockButton } from "./interlock.js";
import { PRESETS, send as build } from "./messages.js";
import { Overlay } from "./overlay.js";
import { onPress } from "./press.js";
import { SceneControl } from "./scene.js";
import { SpeedControl } from "./speed.js";
import { initialState } from "./state.js";
import { Touchpad } from "./touchpad.js";
import { ViewerPanel } from "./viewer.js";
import { errorSentence, ikSentence, sentence } from "./words.js";

const $ = (sel) => document.querySelector(sel);
const STEP_M = 0.01;
const JOG_FRACTIONS = [0.1, 0.25, 0.5, 1];
const MESSAGE_MS = 12000;

const saved = {
  get(key, fallback) {
    try { const v = localStorage.getItem(`mtrc.${key}`); return v === null ? fallback : v; } catch { return fallback; }
  },
  set(key, value) { try { localStorage.setItem(`mtrc.${key}`, value); } catch { /* blocked */ } },
};

const token = new URLSearchParams(location.search).get("token") || "";

// The screens are the tabs (index.html: `data-mode`, and `data-touch` for a screen on the
// touch area: `gestures` or `fingertips`, what the overlay draws); the server's
// `welcome.modes` says which of them it has.
const tabs = [...document.querySelectorAll("#tabs button")];
const tabOf = (mode) => tabs.find((tab) => tab.dataset.mode === mode);
const touchKind = (mode) => (tabOf(mode) && tabOf(mode).dataset.touch) || null;
const stored = saved.get("mode");
// Pending timers of the page's own widgets (handles only; no state another module reads).
const timers = { message: 0, zero: 0, hello: 0, status: 0 };
const page = initialState({
  mode: tabOf(stored) ? stored : tabs[0].dataset.mode,
  synergy: saved.get("synergy", "g1"),
  jog: JOG_FRACTIONS.includes(Number(saved.get("jog"))) ? Number(saved.get("jog")) : 0.25,
  pxPerMm: loadPxPerMm(),
});

// --- parts -----------------------------------------------------------------------------------

const touchpadEl = $("#touchpad");
const conn = new Connection(token, (clientId) => build.hello(
  touchpad.size(),
  Math.round(page.pxPerMm * 1000) / 1000,
  Math.min(16, Math.max(0.1, window.devicePixelRatio || 1)),
  clientId,
), page);
const send = (message) => conn.send(message);
const touchpad = new Touchpad(touchpadEl, (events) => send(build.pointers(events)));
const overlay = new Overlay($("#overlay"));
const interlock = new InterlockButton($("#interlock"), send);
const axes = new AxesScreen($("#axes-grid"), (message) => command(message), () => page.jog);
const speed = new SpeedControl($("#speed-scale"), $("#speed-value"), (message) => command(message));
const scene = new SceneControl($("#scene-panel"), $("#scene-reset"), $("#scene-detail"), (message) => command(message));
const viewer = new ViewerPanel($("#viewer"), $("#viewer-frame"), $("#viewer-off"), $("#btn-viewer"), saved);

/** Send a message only the controller may send, or explain why not. */
function command(message) {
  if (page.role !== "controller") {
    say("This page only watches the robot: press Control to drive it.", "warn");
    return false;
  }
  return send(message);
}

/** Interlock causes (`cause` of an `error` frame or of `state.notice`, and the page's own
 * drop message): a message shown for one of them is no longer true once the interlock is on. */
const INTERLOCK_CAUSES = new Set(["interlock_off", "interlock_dropped"]);

/** Show `text` in the message line (`level`: info, warn or bad; `cause` why, if the server or
 * the page gave one). */
function say(text, level = "bad", cause = null) {
  const el = $("#message");
  el.textContent = text;
  el.dataset.level = level;
  el.dataset.cause = cause || "";
  clearTimeout(timers.message);
  timers.message = setTimeout(() => { el.textContent = ""; el.dataset.cause = ""; }, MESSAGE_MS);
}

/** Once the server's interlock is on again, a message shown because it was off or dropped (a
 * refused command, gestures not applied, a drop) is no longer true: it goes. */
function forgetInterlockOff() {
  const el = $("#message");
  if (INTERLOCK_CAUSES.has(el.dataset.cause)) {
    el.textContent = "";
    el.dataset.cause = "";
    clearTimeout(timers.message);
  }
}

// --- screens ---------------------------------------------------------------------------------

function setMode(next, tell = true) {
  page.update({ mode: next });
  saved.set("mode", next);
  for (const tab of tabs) tab.setAttribute("aria-selected", String(tab.dataset.mode === next));
  for (const panel of document.querySelectorAll("#side .panel")) {
    if (panel.classList.contains("always")) continue;
    panel.hidden = !panel.dataset.for.split(" ").includes(next);
  }
  document.body.dataset.mode = next;
  touchpadEl.hidden = !touchKind(next);
  $("#axes-screen").hidden = next !== "axes";
  $("#arm-screen").hidden = next !== "arm";
  if (!touchKind(next)) touchpad.cancelAll();
  if (next !== "axes") zeroBar.hidden = true;
  if (next === "axes" && page.state) axes.update(page.state.joints);
  if (tell && page.role === "controller") send(build.mode(next));
}

for (const tab of tabs) onPress(tab, () => setMode(tab.dataset.mode));

/** Only the screens the server has (`welcome.modes`) have tabs; a screen it lacks goes. */
function showModes(modes) {
  for (const tab of tabs) tab.hidden = !modes.includes(tab.dataset.mode);
  if (!modes.includes(page.mode)) {
    const first = tabs.find((tab) => !tab.hidden);
    if (first) setMode(first.dataset.mode);
  }
}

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
  page.update({ synergy: name });
  saved.set("synergy", name);
  markSynergy(name);
  command(build.synergy(name));
}
for (const button of document.querySelectorAll("[data-preset]")) {
  if (!PRESETS.includes(button.dataset.preset)) throw new Error(`no preset ${button.dataset.preset}`);
  onPress(button, () => command(build.amplitudes(button.dataset.preset)));
}

// fingertip plane and arm steps
const vector = (text) => text.split(",").map(Number);
for (const button of document.querySelectorAll("[data-plane]")) {
  onPress(button, () => command(build.plane(vector(button.dataset.plane))));
}
for (const button of document.querySelectorAll("[data-step]")) {
  onPress(button, () => command(build.armStep(vector(button.dataset.step).map((v) => Math.sign(v) * STEP_M))));
}
onPress($("#arm-home"), () => command(build.armHome()));

// axes: Stop, All Zero with an inline confirmation (a modal dialog would make the interlock
// button inert and so release it), the jog speed of + and -
onPress($("#axes-stop"), () => command(build.stop()));
const zeroBar = $("#zero-confirm-bar");
onPress($("#axes-zero"), () => {
  zeroBar.hidden = false;
  clearTimeout(timers.zero);
  timers.zero = setTimeout(() => { zeroBar.hidden = true; }, 10000);
});
onPress($("#zero-cancel"), () => { zeroBar.hidden = true; });
onPress($("#zero-confirm"), () => {
  zeroBar.hidden = true;
  command(build.allZero());
});
const markJog = choices($("#jog"), JOG_FRACTIONS, (f) => `${f * 100} %`, (f) => {
  page.update({ jog: f });
  saved.set("jog", String(f));
  markJog(f);
});
markJog(page.jog);

// --- tools -------------------------------------------------------------------------------------

const controlButton = $("#btn-control");
onPress(controlButton, () => conn.control(page.role !== "controller"));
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
  page.update({ pxPerMm: value });
  conn.hello();
});

// Screen wake lock (secure pages only: https, or http://localhost / 127.0.0.1): asked for on a
// user gesture (the interlock's press, the Full button), and again whenever the page becomes
// visible once it was asked for (browsers release it while the page is hidden). Its state is
// the status line's data-wake-lock: "off" (never asked for), "pending", "held", "released"
// (let go by the browser), "refused" (the browser said no) or "unavailable" (no Wake Lock API
// here); a chip says "screen may sleep" when it was asked for and is not held.
const wake = { sentinel: null, wanted: false };
function setWake(state) {
  page.update({ wake: state });
  $("#status").dataset.wakeLock = state;
  renderStatus();
}
async function keepAwake() {
  wake.wanted = true;
  if (!("wakeLock" in navigator)) { setWake("unavailable"); return; }
  if (document.hidden || wake.sentinel || page.wake === "pending") return;
  setWake("pending");
  try {
    const sentinel = await navigator.wakeLock.request("screen");
    wake.sentinel = sentinel;
    sentinel.addEventListener("release", () => {
      if (wake.sentinel === sentinel) wake.sentinel = null;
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
    say("The interlock dropped and the robot stopped (the page or its connection was late). Lift your finger and press again.", "bad", "interlock_dropped");
  }
  renderStatus();
});
document.addEventListener("visibilitychange", () => {
  if (document.hidden) { touchpad.cancelAll(); axes.stopMoving(); } else if (wake.wanted) keepAwake();
});

new ResizeObserver(() => {
  clearTimeout(timers.hello);
  timers.hello = setTimeout(() => conn.hello(), 150);
}).observe(touchpadEl);

// --- server messages -----------------------------------------------------------------------

page.subscribe("welcome", (w) => {
  if (!w.synergies.includes(page.synergy)) page.update({ synergy: w.synergies[0] || "g1" });
  markSynergy = choices($("#synergy-select"), w.synergies, (name) => name, chooseSynergy);
  markSynergy(page.synergy);
  showModes(w.modes);
  axes.build(w.joints);
  viewer.setUrl(w.viewer_url);
});

page.subscribe("role", (role) => {
  const controller = role === "controller";
  controlButton.setAttribute("aria-pressed", String(controller));
  controlButton.textContent = controller ? "Give up control" : "Take control";
  speed.setEnabled(controller);
  interlock.setController(controller, page.connection === "open" ? "watching only" : "not connected");
  if (controller) {
    controlRetries.count = 0;
    send(build.mode(page.mode));
    if (page.synergy) send(build.synergy(page.synergy));
  }
  renderStatus();
});

page.subscribe("state", (state, { before }) => {
  interlock.serverState(Boolean(state.interlock), state.ack_t);
  showReadouts(state);
  if (page.mode === "axes") axes.update(state.joints);
  speed.update(state.speed_scale);
  scene.update(state.scene);
  const tips = state.fingertips || [];
  overlay.track(tips);
  if (touchpad.down.size === 0) touchpad.forgetLifted(new Set(tips.map((f) => overlay.pointerOf(f))));
  if (before) tellNews(before, state);
  if (!before || before.interlock !== state.interlock || before.robot !== state.robot) renderStatus();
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
  if (notice && (!before.notice || before.notice.n !== notice.n)) {
    say(sentence(notice.detail), "warn", notice.cause);
  }
  if (state.robot !== before.robot && state.robot === "lost") {
    say(sentence(state.robot_detail || "The robot stopped answering: it is stopped until it is back."));
  }
  if (state.interlock) forgetInterlockOff(); // last: also a notice that came in this frame
}

const controlRetries = { count: 0 };
conn.addEventListener("error", (e) => {
  const err = e.detail;
  say(errorSentence(err), err.code === "not_controller" || err.ref === "control" ? "warn" : "bad", err.cause);
  // The lease is kept a few seconds for a page that lost its connection: ask again then.
  if (err.ref === "control" && /try again/.test(err.detail) && controlRetries.count < 8) {
    controlRetries.count += 1;
    setTimeout(() => { if (conn.wantControl && page.role !== "controller") conn.control(true); }, 2000);
  }
});
page.subscribe("connection", (connection) => {
  if (connection !== "open") { touchpad.cancelAll(); interlock.setController(false, "not connected"); }
  else interlock.setController(page.role === "controller", "watching only");
  if (connection === "refused") {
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
  const open = page.connection === "open";
  const lastState = page.state;
  const connection = {
    open: ["connected", "ok"],
    connecting: page.retries > 0 ? ["disconnected: reconnecting…", "bad"] : ["connecting…", "wait"],
    closed: ["disconnected: reconnecting…", "bad"],
    refused: ["pairing token no longer valid: scan the QR code again", "bad"],
  }[page.connection] || [page.connection, "wait"];
  chip("status-connection", ...connection);
  const controller = page.role === "controller";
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
  const ms = page.latencyMs;
  const latency = open && ms !== null ? [`${ms.toFixed(0)} ms`, ms <= 100 ? "ok" : ms <= 250 ? "warn" : "bad"] : ["– ms", "wait"];
  chip("status-latency", ...latency, "round trip of the latest heartbeat");
  $("#status-wake").hidden = !(wake.wanted && page.wake !== "held" && page.wake !== "pending");
  const bad = connection[1] === "bad" || (lastState && open && lastState.robot !== "ok");
  $("#status").classList.toggle("bad", Boolean(bad));
}

// --- one loop per animation frame: heartbeats, touches, overlay ------------------------------

function frame(now) {
  interlock.beat(now);
  touchpad.flush(conn.buffered() > 32768);
  const kind = touchKind(page.mode);
  if (kind) overlay.draw(kind, touchpad.last, page.state);
  if (now - timers.status > 250) { renderStatus(); timers.status = now; }
  requestAnimationFrame(frame);
}

setMode(page.mode, false);
conn.open();
requestAnimationFrame(frame);

// For scripts and browser tests: read-only views of the page's state.
window.mtrc = {
  get state() { return page.state; },
  get welcome() { return page.welcome; },
  get role() { return page.role; },
  get mode() { return page.mode; },
  get latencyMs() { return page.latencyMs; },
  get connection() { return page.connection; },
  get wakeLock() { return page.wake; },
  get interlock() { return interlock.state; },
  // for web/task.js (user studies): a trial's screen and settings, as the operator's own
  // tab press and messages would set them (so the session's log records them)
  showScreen(next) { setMode(next); },
  send(message) { return send(message); },
};
