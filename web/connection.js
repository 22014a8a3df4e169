// The websocket to the server (docs/protocol.md "Websocket"): connect with the page's token,
// say hello, ask for the controller lease, reconnect after a loss. Times `t` are
// performance.now() milliseconds.
//
// A socket that closes before it ever opened, or with 1008 before the welcome, may have been
// refused for its token (a server restarted with a new one): the page asks
// `GET /token-check?token=...` (200 valid, 403 not) and, when the token is no longer valid,
// stops reconnecting (`connection` "refused") instead of trying for ever.
//
// The connection's status, the lease, the latency and the latest frames go into the page's
// state object (state.js); `error` frames, which are news rather than state, are events.

import { readFrame, send } from "./messages.js";

const RETRY_MS = [300, 700, 1500, 3000];

export class Connection extends EventTarget {
  /**
   * @param {string} token the pairing token
   * @param {() => object} helloMessage returns the `hello` message (messages.js `send.hello`)
   *   for a client id
   * @param {import("./state.js").PageState} page the page's state object
   */
  constructor(token, helloMessage, page) {
    super();
    this.token = token;
    this.helloMessage = helloMessage;
    this.page = page;
    this.clientId = Connection.clientId();
    this.ws = null;
    this.wantControl = true;
  }

  /** A random id per page session, kept across reloads of this tab (sessionStorage). */
  static clientId() {
    const key = "mtrc.client_id";
    let id = null;
    try { id = sessionStorage.getItem(key); } catch { /* storage blocked */ }
    if (!id) {
      const bytes = new Uint8Array(12);
      crypto.getRandomValues(bytes);
      id = Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
      try { sessionStorage.setItem(key, id); } catch { /* storage blocked */ }
    }
    return id;
  }

  url() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    return `${scheme}//${location.host}/ws?token=${encodeURIComponent(this.token)}`;
  }

  open() {
    this.page.update({ connection: "connecting" });
    const ws = new WebSocket(this.url());
    this.ws = ws;
    let opened = false;
    ws.onopen = () => {
      opened = true;
      this.page.update({ retries: 0, connection: "open" });
      this.hello(true);
      if (this.wantControl) this.send(send.control(true));
    };
    ws.onmessage = (event) => this._onMessage(event.data);
    ws.onclose = (event) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.page.update({ connection: "closed", role: "observer" });
      const suspicious = !opened || (event.code === 1008 && !this._welcomed);
      this._welcomed = false;
      (suspicious ? this.tokenValid() : Promise.resolve(true)).then((valid) => {
        if (valid === false) {
          this.page.update({ connection: "refused" });
          return; // a new pairing is needed: scan the QR code again
        }
        const delay = RETRY_MS[Math.min(this.page.retries, RETRY_MS.length - 1)];
        this.page.update({ retries: this.page.retries + 1 });
        this.retryAt = performance.now() + delay;
        setTimeout(() => this.open(), delay);
      });
    };
  }

  /** Whether the server takes this page's token: true, false, or null when it cannot be
   * asked (the server is down). */
  async tokenValid() {
    try {
      const response = await fetch(`/token-check?token=${encodeURIComponent(this.token)}`, {
        cache: "no-store",
        credentials: "omit",
      });
      if (response.status === 200) return true;
      if (response.status === 403) return false;
      return null;
    } catch {
      return null;
    }
  }

  /** Send a client message (adds `t`); its `t`, or false if the socket is not open. */
  send(message) {
    const ws = this.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return false;
    const t = performance.now();
    ws.send(JSON.stringify({ ...message, t }));
    return t;
  }

  /** The touch geometry: on connecting, and again when it changed (resize, calibration);
   * the server starts gestures afresh on each hello. */
  hello(force = false) {
    const message = this.helloMessage(this.clientId);
    const key = JSON.stringify(message);
    if (!force && key === this._lastHello) return;
    if (this.send(message)) this._lastHello = key;
  }

  /** Ask for (true) or give up (false) the controller lease. */
  control(take) {
    this.wantControl = take;
    this.send(send.control(take));
  }

  /** Bytes waiting in the socket's send buffer (no backpressure in the WebSocket API). */
  buffered() {
    return this.ws ? this.ws.bufferedAmount : 0;
  }

  _onMessage(data) {
    const frame = readFrame(data);
    if (!frame) return;
    if (frame.type === "welcome") {
      this._welcomed = true;
      this._fresh = true; // the next state has no state before it to tell news against
      this.page.update({ welcome: frame });
    } else if (frame.type === "state") {
      // Round trip of the newest heartbeat: measured on the first state that echoes it.
      if (typeof frame.ack_t === "number" && frame.ack_t !== this._lastAck) {
        this._lastAck = frame.ack_t;
        this.page.update({ latencyMs: Math.max(0, performance.now() - frame.ack_t) });
      }
      this.page.update({ role: frame.role });
      this.page.update({ before: this._fresh ? null : this.page.state, state: frame });
      this._fresh = false;
    } else if (frame.type === "error") {
      this.dispatchEvent(new CustomEvent("error", { detail: frame }));
    }
  }
}
