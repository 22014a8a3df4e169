// mtrc tablet page: five screens as tabs, the interlock, the touch area, the 3D view panel.
// Plain ES modules, no build step. The server decides everything: the page sends raw touches,
// button presses and heartbeats, and shows the `state` it gets back (<= 30 Hz).

import { AxesScreen } from "./axes.js";
import { loadPxPerMm, setupCalibration } from "./calibration.js";
import { Connection } from "./connection.js";
import { InterlockButton } from "./interlock.js";
import { Overlay } from "./overlay.js";
import { SpeedControl } from "./speed.js";
import { Touchpad } from "./touchpad.js";

const $ = (sel) => document.querySelector(sel);
const MODES = ["synergy_absolute", "synergy_relative", "fingertips", "axes", "arm"];
const TOUCH_MODES = new Set(["synergy_absolute", "synergy_relative", "fingertips"]);
const STEP_M = 0.01;

const store = {
  get(key, fallback) {
    try { const v = localStorage.getItem(`mtrc.${key}`); return v === null ? fallback : v; } catch { return fallback; }
  },
  set(key, value) { try { localStorage.setItem(`mtrc.${key}`, value); } catch { /* blocked */ } },
};

const token = new URLSearchParams(location.search).get("token") || "";
let mode = MODES.includes(store.get("mode")) ? store.get("mode") : "synergy_absolute";
let synergy = store.get("synergy", "g1");
let pxPerMm = loadPxPerMm();
let lastState = null;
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
const axes = new AxesScreen($("#axes-grid"), send, () => Number($("#jog").value) / 100);
const speed = new SpeedControl($("#speed-scale"), $("#speed-value"), (message) => command(message));

/** Send a message only the controller may send, or explain why not. */
function command(message) {
  if (conn.role !== "controller") {
    showMessage("Observer: take control first (Control button).");
    return false;
  }
  return send(message);
}

function showMessage(text) {
  const el = $("#message");
  el.textContent = text;
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => { el.textContent = ""; }, 5000);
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
  touchpadEl.hidden = !TOUCH_MODES.has(next);
  $("#axes-screen").hidden = next !== "axes";
  $("#arm-screen").hidden = next !== "arm";
  if (!TOUCH_MODES.has(next)) touchpad.cancelAll();
  if (tell && conn.role === "controller") send({ type: "mode", mode: next });
}

for (const tab of document.querySelectorAll("#tabs button")) {
  tab.addEventListener("click", () => setMode(tab.dataset.mode));
}

// synergy screens
const select = $("#synergy-select");
select.addEventListener("change", () => {
  synergy = select.value;
  store.set("synergy", synergy);
  command({ type: "synergy", name: synergy });
});
for (const button of document.querySelectorAll("[data-preset]")) {
  button.addEventListener("click", () => command({ type: "amplitudes", preset: button.dataset.preset }));
}

// fingertip plane and arm steps
const vector = (text) => text.split(",").map(Number);
for (const button of document.querySelectorAll("[data-plane]")) {
  button.addEventListener("click", () => command({ type: "plane", offset: vector(button.dataset.plane) }));
}
for (const button of document.querySelectorAll("[data-step]")) {
  button.addEventListener("click", () => command({ type: "arm", step: vector(button.dataset.step).map((v) => Math.sign(v) * STEP_M) }));
}
$("#arm-home").addEventListener("click", () => command({ type: "arm", home: true }));

// axes
$("#axes-stop").addEventListener("click", () => command({ type: "stop" }));
$("#jog").addEventListener("input", () => { $("#jog-value").textContent = `${$("#jog").value} %`; });
// All Zero asks for a confirmation inline (a modal dialog would make the interlock button
// inert and so release it).
const zeroBar = $("#zero-confirm-bar");
let zeroTimer = 0;
$("#axes-zero").addEventListener("click", () => {
  zeroBar.hidden = false;
  clearTimeout(zeroTimer);
  zeroTimer = setTimeout(() => { zeroBar.hidden = true; }, 8000);
});
$("#zero-cancel").addEventListener("click", () => { zeroBar.hidden = true; });
$("#zero-confirm").addEventListener("click", () => {
  zeroBar.hidden = true;
  command({ type: "all_zero", confirm: true });
});

// --- tools -------------------------------------------------------------------------------------

const controlButton = $("#btn-control");
controlButton.addEventListener("click", () => conn.control(conn.role !== "controller"));

const viewerPanel = $("#viewer");
const viewerFrame = $("#viewer-frame");
let viewerShown = store.get("viewer", window.innerWidth > 820 ? "shown" : "hidden") === "shown";
function showViewer(shown) {
  viewerShown = shown;
  store.set("viewer", shown ? "shown" : "hidden");
  viewerPanel.classList.toggle("hidden", !shown);
  $("#btn-viewer").setAttribute("aria-pressed", String(shown));
  const url = conn.welcome && conn.welcome.viewer_url;
  if (shown && url) {
    if (viewerFrame.getAttribute("src") !== url) viewerFrame.src = url;
    viewerFrame.hidden = false;
    $("#viewer-off").hidden = true;
  } else {
    viewerFrame.hidden = true;
    viewerFrame.removeAttribute("src"); // a hidden view costs nothing
    $("#viewer-off").hidden = false;
    $("#viewer-off").textContent = url || !conn.welcome ? "3D view hidden" : "3D view off on this server";
  }
}
$("#btn-viewer").addEventListener("click", () => showViewer(!viewerShown));

// viser's client switches to its phone layout below 576 px; a narrower panel shows it at
// VIEWER_MIN_W px, scaled down.
const VIEWER_MIN_W = 640;
new ResizeObserver(() => {
  const w = viewerPanel.clientWidth;
  const h = viewerPanel.clientHeight;
  const scale = w > 0 && w < VIEWER_MIN_W ? w / VIEWER_MIN_W : 1;
  viewerFrame.style.width = `${w / scale}px`;
  viewerFrame.style.height = `${h / scale}px`;
  viewerFrame.style.transform = scale === 1 ? "" : `scale(${scale})`;
}).observe(viewerPanel);

// Full screen (on the Full button: browsers allow it only on a user gesture) also keeps the
// screen awake; the button shows whether the page is in full screen.
const fullscreenButton = $("#btn-fullscreen");
fullscreenButton.addEventListener("click", () => {
  const el = document.documentElement;
  keepAwake();
  if (document.fullscreenElement || document.webkitFullscreenElement) {
    (document.exitFullscreen || document.webkitExitFullscreen).call(document);
  } else if (el.requestFullscreen) el.requestFullscreen().catch(() => showMessage("Full screen is not allowed here."));
  else if (el.webkitRequestFullscreen) el.webkitRequestFullscreen();
  else showMessage("This browser has no full screen for pages (add it to the home screen).");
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
// here); the status line says "screen may sleep" when it was asked for and is not held.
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
$("#interlock").addEventListener("engage", keepAwake);
document.addEventListener("visibilitychange", () => {
  if (document.hidden) { touchpad.cancelAll(); axes.stopMoving(); } else if (wakeWanted) keepAwake();
});
$("#interlock").addEventListener("pointerup", () => axes.stopMoving());

let resizeTimer = 0;
new ResizeObserver(() => { clearTimeout(resizeTimer); resizeTimer = setTimeout(() => conn.hello(), 150); }).observe(touchpadEl);

// --- server messages -----------------------------------------------------------------------

conn.addEventListener("welcome", (e) => {
  const w = e.detail;
  select.replaceChildren(...w.synergies.map((name) => new Option(name, name)));
  if (!w.synergies.includes(synergy)) synergy = w.synergies[0];
  select.value = synergy;
  axes.build(w.joints);
  showViewer(viewerShown);
});

conn.addEventListener("role", () => {
  const controller = conn.role === "controller";
  controlButton.setAttribute("aria-pressed", String(controller));
  controlButton.textContent = controller ? "Release" : "Control";
  speed.setEnabled(controller);
  if (controller) {
    controlRetries = 0;
    send({ type: "mode", mode });
    send({ type: "synergy", name: synergy });
  } else {
    interlock.release();
  }
  renderStatus();
});

conn.addEventListener("state", (e) => {
  const before = lastState;
  lastState = e.detail;
  if (!before || before.interlock !== lastState.interlock || before.robot !== lastState.robot) renderStatus();
  const amps = lastState.amplitudes || [];
  for (const span of document.querySelectorAll("[data-amp]")) {
    const v = amps[Number(span.dataset.amp)];
    span.textContent = typeof v === "number" ? v.toFixed(1) : "–";
  }
  const palm = lastState.palm;
  $("#palm-readout").textContent = palm ? palm.map((v) => `${(v * 100).toFixed(1)}`).join(", ") + " cm" : "–";
  if (mode === "axes") axes.update(lastState.joints);
  speed.update(lastState.speed_scale);
  const tips = lastState.fingertips || [];
  overlay.track(tips);
  if (touchpad.down.size === 0) touchpad.forgetLifted(new Set(tips.map((f) => overlay.pointerOf(f))));
});

let controlRetries = 0;
conn.addEventListener("error", (e) => {
  const err = e.detail;
  showMessage(`${err.code}${err.ref ? ` (${err.ref})` : ""}: ${err.detail}`);
  // The lease is kept a few seconds for a page that lost its connection: ask again then.
  if (err.ref === "control" && /try again/.test(err.detail) && controlRetries < 8) {
    controlRetries += 1;
    setTimeout(() => { if (conn.wantControl && conn.role !== "controller") conn.control(true); }, 2000);
  }
});
conn.addEventListener("status", () => {
  if (conn.state !== "open") { touchpad.cancelAll(); interlock.release(); }
  renderStatus();
});

// --- status: connection, role, robot, interlock, latency; always visible --------------------

function renderStatus() {
  const el = $("#status");
  const parts = [];
  let bad = false;
  if (conn.state === "open") parts.push("connected");
  else if (conn.state === "refused") { parts.push("refused: wrong or missing token"); bad = true; }
  else if (conn.state === "closed") { parts.push("disconnected, reconnecting"); bad = true; }
  else parts.push("connecting");
  if (conn.state === "open") {
    parts.push(conn.role === "controller" ? "controller" : "observer");
    if (lastState) {
      parts.push(`robot ${lastState.robot}`);
      parts.push(lastState.interlock ? "interlock engaged" : "interlock off");
      if (lastState.robot !== "ok") bad = true;
    }
    if (conn.latencyMs !== null) parts.push(`${conn.latencyMs.toFixed(0)} ms`);
  }
  if (wakeWanted && wakeState !== "held" && wakeState !== "pending") parts.push("screen may sleep");
  el.textContent = parts.join(" · ");
  el.classList.toggle("bad", bad);
  el.classList.toggle("ok", !bad && conn.role === "controller");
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
};
