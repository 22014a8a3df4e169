// Sentences for a person (docs/protocol.md "The page", `message`): what happened and what to do,
// without protocol field names. The server's `error` frames and `state.ik` carry a `detail`
// sentence; the common refusals get the page's own words, anything else the server's.

const IK_WORDS = {
  1: "The robot cannot reach that target: it stays where it is. Try a point nearer the middle.",
  2: "Every way to that target would hit the robot itself or the table: it stays where it is.",
  3: "The motion planner did not answer in time: the robot holds. Try again.",
  10: "That target needs too big a swing of an arm joint at once: refused, the arm stays. Move in smaller steps.",
  11: "The best fit for that target was not good enough: the robot holds its last pose.",
};

/** The sentence for an `error` frame ({code, detail, ref, cause}). */
export function errorSentence(error) {
  const detail = String(error.detail || "");
  if (error.code === "not_controller") {
    return "This page only watches the robot: press Control to drive it.";
  }
  if (error.code === "rate_limited") {
    return "Too many touches at once: some were dropped. Slow down a little.";
  }
  if (error.code === "refused") {
    if (error.cause === "interlock_off") {
      return "Nothing moved: the interlock is off. Hold the round button with one finger, then press again.";
    }
    if (/joint states stopped arriving/.test(detail)) {
      return "The robot is not answering: it is stopped until its joint states come back.";
    }
    if (/waiting for the robot's joint states/.test(detail)) {
      return "The robot is not ready yet (waiting for its joint states): try again in a moment.";
    }
    if (/holds the controller lease/.test(detail)) {
      return "Another page is driving the robot; this one watches. Press Control to ask again later.";
    }
    if (/kept for a page that lost its connection/.test(detail)) {
      const wait = detail.match(/try again in (\d+) s/);
      return `The robot is kept for a tablet that just lost its connection: this page asks again${wait ? ` in ${wait[1]} s` : " soon"}.`;
    }
    if (/shutting down/.test(detail)) return "The server is shutting down: the robot is stopped and held.";
    if (/speed scale .* is above/.test(detail)) {
      return "That speed is above this server's limit: the robot keeps its speed.";
    }
  }
  if (error.code === "bad_message") {
    return `The server could not take what the page sent (${detail}). Reload the page.`;
  }
  return sentence(detail || `The server refused that (${error.code}).`);
}

/** The sentence for a failed `state.ik` ({ok, error_code, detail}). */
export function ikSentence(ik) {
  if (ik.detail) return sentence(ik.detail);
  return IK_WORDS[ik.error_code] || `The motion planner could not do that (code ${ik.error_code}): the robot holds.`;
}

/** `text` starting with a capital and ending with a full stop. */
export function sentence(text) {
  const t = String(text).trim();
  if (!t) return t;
  const head = t[0].toUpperCase() + t.slice(1);
  return /[.!?]$/.test(head) ? head : `${head}.`;
}
