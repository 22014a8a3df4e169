// The dead-man button: held = the robot may move. While held the page sends `heartbeat` at
// least every 100 ms, from a timer and from animation frames (browsers delay timers during
// touches); the server stops the robot 250 ms after the last one. Released (finger up,
// cancelled, capture lost, page hidden) it sends `interlock {engaged: false}` at once.
//
// What the button shows is the truth (docs/protocol.md "The page", `data-state`):
// - `off`: not pressed (or pressed and not yet confirmed by the server);
// - `engaged`: pressed, and the server's effective interlock (`state.interlock`) is true;
// - `dropped`: pressed, but the server's effective interlock is false while this page holds the
//   lease (heartbeats were late, the connection hiccuped): lift and press again;
// - `observer`: this page does not hold the lease; the button is disabled.
// Only states that the server sent after it took the press count: the press is followed by a
// heartbeat, and a state whose `ack_t` is at least that heartbeat's `t` came after both.

import { send } from "./messages.js";

const HELD_EVERY_MS = 50;
const IDLE_EVERY_MS = 500; // for the latency read-out only
const CONFIRM_MS = 1000; // a press the server has not confirmed by then counts as dropped

const WORDS = {
  off: ["▶", "hold to move"],
  waiting: ["…", "engaging"],
  engaged: ["❚❚", "engaged"],
  dropped: ["!", "dropped: lift, press again"],
  observer: ["○", "watching only"],
};

export class InterlockButton extends EventTarget {
  /**
   * @param {HTMLElement} button
   * @param {(message: object) => number|false} send returns the message's `t`, false if not sent
   */
  constructor(button, send) {
    super();
    this.button = button;
    this.send = send;
    this.held = null; // the pointerId (or "key") holding it
    this.lastBeat = -Infinity;
    this.controller = false;
    this.pressT = null; // `t` of the heartbeat sent with the press
    this.pressedAt = 0;
    this.confirmed = false;
    this.serverOn = false;
    this.state = "off";
    const on = (name, fn) => button.addEventListener(name, fn, { passive: false });
    on("pointerdown", (e) => {
      e.preventDefault();
      if (this.held !== null || !this.controller) return;
      try { button.setPointerCapture(e.pointerId); } catch { /* gone */ }
      this.engage(e.pointerId);
    });
    const release = (e) => { if (this.held === e.pointerId) this.release(); };
    on("pointerup", release);
    on("pointercancel", release);
    on("lostpointercapture", release);
    on("contextmenu", (e) => e.preventDefault());
    on("touchstart", (e) => e.preventDefault());
    // Desktop: holding the space bar works like holding the button.
    window.addEventListener("keydown", (e) => {
      if (e.code === "Space" && !e.repeat && this.held === null && this.controller && !isTyping(e.target)) {
        e.preventDefault();
        this.engage("key");
      }
    });
    window.addEventListener("keyup", (e) => { if (e.code === "Space" && this.held === "key") this.release(); });
    window.addEventListener("blur", () => this.release());
    document.addEventListener("visibilitychange", () => { if (document.hidden) this.release(); });
    setInterval(() => { this.beat(); this._show(); }, HELD_EVERY_MS);
    this._show();
  }

  get engaged() { return this.held !== null; }

  engage(holder) {
    this.held = holder;
    this.confirmed = false;
    this.pressedAt = performance.now();
    this.send(send.interlock(true));
    const t = this.send(send.heartbeat());
    this.pressT = typeof t === "number" ? t : null;
    this.lastBeat = performance.now();
    this._show();
    this.dispatchEvent(new CustomEvent("engage"));
  }

  release() {
    if (this.held === null) return;
    this.held = null;
    this.send(send.interlock(false));
    this._show();
    this.dispatchEvent(new CustomEvent("release"));
  }

  /** This page holds the controller lease (true) or not (false; `why` in words). */
  setController(controller, why = "watching only") {
    this.controller = controller;
    this.why = why;
    if (!controller) this.release();
    this.button.dataset.look = "";
    this._show();
  }

  /** A `state` from the server: its effective interlock and the heartbeat it acknowledges. */
  serverState(interlock, ackT) {
    this.serverOn = interlock;
    const after = this.pressT !== null && typeof ackT === "number" && ackT >= this.pressT;
    if (this.held !== null && after) {
      if (interlock) this.confirmed = true;
      else if (!this.confirmed) this.confirmed = "refused";
    }
    this._show();
  }

  /** Send a heartbeat if one is due (called from the timer and every animation frame). */
  beat(now = performance.now()) {
    const every = this.held !== null ? HELD_EVERY_MS : IDLE_EVERY_MS;
    if (now - this.lastBeat >= every * 0.8) {
      if (this.send(send.heartbeat())) this.lastBeat = now;
    }
  }

  _current() {
    if (!this.controller) return "observer";
    if (this.held === null) return "off";
    if (this.confirmed === true) return this.serverOn ? "engaged" : "dropped";
    if (this.confirmed === "refused" || performance.now() - this.pressedAt > CONFIRM_MS) return "dropped";
    return "waiting";
  }

  _show() {
    const look = this._current();
    const state = look === "waiting" ? "off" : look;
    const changed = state !== this.state;
    this.state = state;
    const b = this.button;
    if (b.dataset.look !== look) {
      b.dataset.look = look;
      b.dataset.state = state;
      b.disabled = look === "observer";
      b.setAttribute("aria-pressed", String(this.held !== null));
      const [icon, words] = WORDS[look];
      const text = look === "observer" && this.why ? this.why : words;
      b.querySelector(".icon").textContent = icon;
      b.querySelector(".text").textContent = text;
      b.title = look === "observer"
        ? "Another page drives the robot, or this one gave control up: press Control to ask for it"
        : "Hold while the robot may move (dead-man button)";
    }
    if (changed) this.dispatchEvent(new CustomEvent("state", { detail: state }));
  }
}

function isTyping(target) {
  return target instanceof HTMLInputElement || target instanceof HTMLSelectElement;
}
