// Every websocket message of the page (docs/protocol.md "Websocket"), in one place: the
// messages it sends (type and fields, and a builder each) and the server frames it reads (type
// and the fields it uses). No other module writes a message `type` or a field name of a sent
// message; they call the builders below.
//
// The table between the `messages:begin` and `messages:end` markers is plain JSON, so
// tests/web/test_message_drift.py reads it without a JavaScript engine and compares it with the
// server's pydantic models (mtrc/touch/protocol.py, mtrc/touch/server_messages.py): a field
// renamed on either side fails that test. `t` (the client's send time [ms]) is added to every
// sent message by connection.js, and is not listed.
//
// `client`: each message the page sends -> all its fields (exactly the model's, but `t`).
// `client_values`: "type.field" -> the values the page may send for it.
// `server`: each frame (and nested record, "frame.field") the page reads -> the fields it
// reads (each one the server's model has).

export const MESSAGES = /* messages:begin */ {
  "client": {
    "hello": ["v", "width", "height", "px_per_mm", "dpr", "client_id"],
    "control": ["take"],
    "mode": ["mode"],
    "pointers": ["events"],
    "pointers.events": ["id", "phase", "x", "y"],
    "interlock": ["engaged"],
    "heartbeat": [],
    "synergy": ["name"],
    "amplitudes": ["preset"],
    "axis": ["joint", "velocity"],
    "stop": [],
    "all_zero": ["confirm"],
    "arm": ["step", "home"],
    "plane": ["offset"],
    "speed_scale": ["value"],
    "scene_reset": []
  },
  "client_values": {
    "amplitudes.preset": ["zero", "max"],
    "pointers.events.phase": ["down", "move", "up", "cancel"]
  },
  "server": {
    "welcome": ["v", "role", "joints", "synergies", "modes", "viewer_url"],
    "welcome.joints": ["name", "max_velocity", "controllable", "coupled_to"],
    "state": ["robot", "robot_detail", "ack_t", "interlock", "mode", "role", "joints",
              "gestures", "amplitudes", "palm", "fingertips", "ik", "speed_scale", "notice",
              "scene"],
    "state.joints": ["names", "target", "measured"],
    "state.gestures": ["pointers", "center", "size", "orientation", "locked"],
    "state.fingertips": ["link", "pointer", "present", "world"],
    "state.ik": ["ok", "ms", "error_code", "detail"],
    "state.notice": ["n", "detail", "cause"],
    "state.speed_scale": ["value", "max"],
    "state.scene": ["detail"],
    "error": ["code", "detail", "ref", "cause"]
  }
} /* messages:end */;

/** The server frame types the page reads. */
export const SERVER_TYPES = new Set(
  Object.keys(MESSAGES.server).filter((name) => !name.includes(".")),
);

/** The amplitude presets (`amplitudes.preset`). */
export const PRESETS = MESSAGES.client_values["amplitudes.preset"];

/**
 * A client message of `type` with `fields` (without `t`); throws on a type or field the table
 * does not list, so a typo shows at once in the browser's console and in the browser tests.
 */
function message(type, fields = {}) {
  const allowed = MESSAGES.client[type];
  if (!allowed) throw new Error(`messages.js: no client message ${type}`);
  for (const key of Object.keys(fields)) {
    if (!allowed.includes(key)) throw new Error(`messages.js: ${type} has no field ${key}`);
  }
  return { type, ...fields };
}

/** Builders, one per client message (docs/protocol.md "Client to server"); units as there. */
export const send = {
  /** Touch geometry: `size` {width, height} [CSS px], px per mm, device pixel ratio. */
  hello: ({ width, height }, pxPerMm, dpr, clientId) =>
    message("hello", { v: 1, width, height, px_per_mm: pxPerMm, dpr, client_id: clientId }),
  control: (take) => message("control", { take }),
  mode: (mode) => message("mode", { mode }),
  /** `events`: [{id, phase, x, y}] in CSS px of the touch area. */
  pointers: (events) => message("pointers", { events }),
  interlock: (engaged) => message("interlock", { engaged }),
  heartbeat: () => message("heartbeat"),
  synergy: (name) => message("synergy", { name }),
  amplitudes: (preset) => message("amplitudes", { preset }),
  /** Constant-speed move of `joint` [rad/s]; 0 stops it. */
  axis: (joint, velocity) => message("axis", { joint, velocity }),
  stop: () => message("stop"),
  allZero: () => message("all_zero", { confirm: true }),
  /** Palm target step [dx, dy, dz] [m]. */
  armStep: (step) => message("arm", { step }),
  armHome: () => message("arm", { home: true }),
  /** Fingertip plane offset [dx, dy, dz] [m]. */
  plane: (offset) => message("plane", { offset }),
  speedScale: (value) => message("speed_scale", { value }),
  sceneReset: () => message("scene_reset"),
};

/** One pointer event of a `pointers` message (CSS px of the touch area). */
export function pointerEvent(id, phase, { x, y }) {
  return { id, phase, x, y };
}

/** A server text frame as an object, or null when it is not JSON or not a frame the page
 * reads. */
export function readFrame(data) {
  let frame;
  try { frame = JSON.parse(data); } catch { return null; }
  return frame && SERVER_TYPES.has(frame.type) ? frame : null;
}
