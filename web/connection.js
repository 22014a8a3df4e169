// The websocket to the server (docs/protocol.md "Websocket"): connect with the page's token,
// say hello, ask for the controller lease, reconnect after a loss. Times `t` are
// performance.now() milliseconds.
//
// A socket that closes before it ever opened, or with 1008 before the welcome, may have been
// refused for its token (a server restarted with a new one): the page asks
// `GET /token-check?token=...` (200 valid, 403 not) and, when the token is no longer valid,
// stops reconnecting (`state` "refused") instead of trying for ever.

const RETRY_MS = [300, 700, 1500, 3000];

export class Connection extends EventTarget {
  /**
   * @param {string} token the pairing token
   * @param {() => object} helloFields returns width, height, px_per_mm, dpr of the touch area
   */
  constructor(token, helloFields) {
    super();
    this.token = token;
    this.helloFields = helloFields;
    this.clientId = Connection.clientId();
    this.ws = null;
    this.state = "connecting"; // connecting | open | closed | refused (the token is not valid)
    this.welcome = null;
    this.role = "observer";
    this.wantControl = true;
    this.latencyMs = null;
    this.retries = 0;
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
    this.state = "connecting";
    this._emit("status");
    const ws = new WebSocket(this.url());
    this.ws = ws;
    let opened = false;
    ws.onopen = () => {
      opened = true;
      this.retries = 0;
      this.state = "open";
      this.hello(true);
      if (this.wantControl) this.send({ type: "control", take: true });
      this._emit("status");
    };
    ws.onmessage = (event) => this._onMessage(event.data);
    ws.onclose = (event) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.role = "observer";
      this.state = "closed";
      this._emit("status");
      this._emit("role");
      const suspicious = !opened || (event.code === 1008 && !this._welcomed);
      this._welcomed = false;
      (suspicious ? this.tokenValid() : Promise.resolve(true)).then((valid) => {
        if (valid === false) {
          this.state = "refused";
          this._emit("status");
          return; // a new pairing is needed: scan the QR code again
        }
        const delay = RETRY_MS[Math.min(this.retries, RETRY_MS.length - 1)];
        this.retries += 1;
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
    const fields = this.helloFields();
    const key = JSON.stringify(fields);
    if (!force && key === this._lastHello) return;
    if (this.send({ type: "hello", v: 1, ...fields, client_id: this.clientId })) this._lastHello = key;
  }

  /** Ask for (true) or give up (false) the controller lease. */
  control(take) {
    this.wantControl = take;
    this.send({ type: "control", take });
  }

  /** Bytes waiting in the socket's send buffer (no backpressure in the WebSocket API). */
  buffered() {
    return this.ws ? this.ws.bufferedAmount : 0;
  }

  _onMessage(data) {
    let message;
    try { message = JSON.parse(data); } catch { return; }
    if (message.type === "welcome") {
      this.welcome = message;
      this._welcomed = true;
      this._emit("welcome", message);
    } else if (message.type === "state") {
      // Round trip of the newest heartbeat: measured on the first state that echoes it.
      if (typeof message.ack_t === "number" && message.ack_t !== this._lastAck) {
        this._lastAck = message.ack_t;
        this.latencyMs = Math.max(0, performance.now() - message.ack_t);
      }
      if (message.role !== this.role) {
        this.role = message.role;
        this._emit("role");
      }
      this._emit("state", message);
    } else if (message.type === "error") {
      this._emit("error", message);
    }
  }

  _emit(name, detail) {
    this.dispatchEvent(new CustomEvent(name, { detail }));
  }
}
