// The touch area: Pointer Events with pointer capture and coalesced samples, batched once per
// animation frame into `pointers` messages (docs/protocol.md). Coordinates are CSS pixels of the
// touch area, origin top-left. The positions of pointers are kept for the overlay, lifted ones
// too (the fingertip screen draws them hollow).

import { pointerEvent } from "./messages.js";

const MAX_DOWN = 10;
const MAX_EVENTS = 200;

export class Touchpad {
  /**
   * @param {HTMLElement} element the touch area
   * @param {(events: object[]) => void} sendEvents sends one `pointers` message
   */
  constructor(element, sendEvents) {
    this.element = element;
    this.sendEvents = sendEvents;
    this.queue = [];
    this.down = new Map(); // pointerId -> {x, y}
    this.last = new Map(); // pointerId -> {x, y, down}
    this.rect = element.getBoundingClientRect();
    this.coalesced = "getCoalescedEvents" in PointerEvent.prototype;
    const on = (name, fn) => element.addEventListener(name, fn, { passive: false });
    on("pointerdown", (e) => this._down(e));
    on("pointermove", (e) => this._move(e));
    on("pointerup", (e) => this._end(e, "up"));
    on("pointercancel", (e) => this._end(e, "cancel"));
    on("lostpointercapture", (e) => this._end(e, "cancel"));
    on("touchstart", (e) => e.preventDefault());
    on("contextmenu", (e) => e.preventDefault());
    new ResizeObserver(() => { this.rect = element.getBoundingClientRect(); }).observe(element);
  }

  /** The touch area's size [CSS px]; while it is hidden (axis and arm screens), the last size
   * it had, or the window's before it was ever shown. */
  size() {
    const r = this.element.getBoundingClientRect();
    this.rect = r;
    if (r.width >= 1 && r.height >= 1) {
      this.lastSize = { width: Math.round(r.width), height: Math.round(r.height) };
    }
    return this.lastSize || { width: Math.max(1, window.innerWidth), height: Math.max(1, window.innerHeight) };
  }

  _xy(e) {
    const r = this.rect;
    return { x: Math.round((e.clientX - r.left) * 100) / 100, y: Math.round((e.clientY - r.top) * 100) / 100 };
  }

  _down(e) {
    e.preventDefault();
    if (this.down.has(e.pointerId) || this.down.size >= MAX_DOWN) return;
    this.rect = this.element.getBoundingClientRect();
    try { this.element.setPointerCapture(e.pointerId); } catch { /* already gone */ }
    const p = this._xy(e);
    this.down.set(e.pointerId, p);
    this.last.set(e.pointerId, { ...p, down: true });
    this.queue.push(pointerEvent(e.pointerId, "down", p));
  }

  _move(e) {
    if (!this.down.has(e.pointerId)) return;
    e.preventDefault();
    const samples = this.coalesced ? e.getCoalescedEvents() : [];
    for (const s of samples.length ? samples : [e]) {
      const p = this._xy(s);
      this.down.set(e.pointerId, p);
      this.last.set(e.pointerId, { ...p, down: true });
      this.queue.push(pointerEvent(e.pointerId, "move", p));
    }
  }

  _end(e, phase) {
    if (!this.down.has(e.pointerId)) return;
    const p = this._xy(e);
    this.down.delete(e.pointerId);
    this.last.set(e.pointerId, { ...p, down: false });
    this.queue.push(pointerEvent(e.pointerId, phase, p));
  }

  /** Every pointer still down is cancelled (the page is hidden or the socket dropped). */
  cancelAll() {
    for (const [id, p] of this.down) {
      this.queue.push(pointerEvent(id, "cancel", p));
      this.last.set(id, { ...p, down: false });
    }
    this.down.clear();
  }

  /** Forget lifted pointers (no finger down any more and the server reports none). */
  forgetLifted(keep) {
    for (const [id, p] of this.last) if (!p.down && !keep.has(id)) this.last.delete(id);
  }

  /**
   * Send the events queued since the last frame (called once per animation frame). When the
   * socket is congested, each pointer's moves are merged into its latest position.
   */
  flush(congested = false) {
    if (congested) this.queue = mergeMoves(this.queue);
    while (this.queue.length) {
      this.sendEvents(this.queue.splice(0, MAX_EVENTS));
    }
  }
}

/** The events with each run of one pointer's moves reduced to its last move. */
export function mergeMoves(events) {
  const out = [];
  const lastMove = new Map();
  for (const e of events) {
    if (e.phase === "move" && lastMove.has(e.id)) {
      out[lastMove.get(e.id)] = e;
    } else {
      if (e.phase === "move") lastMove.set(e.id, out.length);
      else lastMove.delete(e.id);
      out.push(e);
    }
  }
  return out;
}
