// The page's one state object (docs/page.md "One state object"): what the server said, the
// connection, and the operator's choices. Modules read its fields; they change them only
// through `update`, which then calls the subscribers of each changed field, in the patch's
// order. Nothing else in the page keeps state that another module needs.
//
// Fields:
// - `welcome`: the latest `welcome` frame (null before the first): modes, joints, synergies;
// - `state`, `before`: the latest `state` frame and the one before it (null at first and right
//   after a welcome, so news is told only between two states of one connection);
// - `connection`: connecting | open | closed | refused (the pairing token is not valid);
//   `retries`: reconnection attempts since the socket was last open;
// - `role`: controller | observer; `latencyMs`: the newest heartbeat round trip [ms] or null;
// - `mode`: the screen shown; `synergy`: the chosen synergy's name; `jog`: the axis screen's
//   fraction of an axis's maximum speed; `pxPerMm`: the screen scale [CSS px per mm];
// - `wake`: the screen wake lock (off, pending, held, released, refused, unavailable).

export class PageState {
  constructor(fields) {
    Object.assign(this, fields);
    this._subscribers = new Map();
  }

  /** Set the fields of `patch`; call each changed field's subscribers with (value, this). */
  update(patch) {
    const changed = Object.keys(patch).filter((key) => this[key] !== patch[key]);
    for (const key of changed) this[key] = patch[key];
    for (const key of changed) {
      for (const fn of this._subscribers.get(key) || []) fn(this[key], this);
    }
  }

  /** Call `fn(value, state)` whenever field `key` changes. */
  subscribe(key, fn) {
    if (!this._subscribers.has(key)) this._subscribers.set(key, []);
    this._subscribers.get(key).push(fn);
  }
}

/** The page's state before it connects. */
export function initialState({ mode, synergy, jog, pxPerMm }) {
  return new PageState({
    welcome: null,
    state: null,
    before: null,
    connection: "connecting",
    retries: 0,
    role: "observer",
    latencyMs: null,
    mode,
    synergy,
    jog,
    pxPerMm,
    wake: "off",
  });
}
