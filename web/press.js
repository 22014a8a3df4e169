// Buttons that act on their own pointer events, never on `click`: browsers synthesise no click
// for a tap while another finger is down (one finger holds the interlock, another taps a
// control). Down: the button shows it is pressed (class "pressed", pointer captured); up inside
// the button: the action; up outside, cancel or capture lost: nothing. Enter or Space on a
// focused button acts too (keyboards; the page's Space elsewhere holds the interlock).

/**
 * Make `button` call `action(event)` on a completed press.
 * @param {HTMLElement} button
 * @param {(event: Event) => void} action
 */
export function onPress(button, action) {
  let pointer = null;
  const on = (name, fn) => button.addEventListener(name, fn, { passive: false });
  const end = () => {
    pointer = null;
    button.classList.remove("pressed");
  };
  on("pointerdown", (e) => {
    e.preventDefault();
    if (pointer !== null || button.disabled || (e.pointerType === "mouse" && e.button !== 0)) return;
    pointer = e.pointerId;
    try { button.setPointerCapture(e.pointerId); } catch { /* already gone */ }
    button.classList.add("pressed");
  });
  on("pointermove", (e) => {
    if (e.pointerId === pointer) button.classList.toggle("pressed", inside(button, e));
  });
  on("pointerup", (e) => {
    if (e.pointerId !== pointer) return;
    const hit = inside(button, e);
    end();
    if (hit && !button.disabled) action(e);
  });
  on("pointercancel", (e) => { if (e.pointerId === pointer) end(); });
  on("lostpointercapture", (e) => { if (e.pointerId === pointer) end(); });
  on("contextmenu", (e) => e.preventDefault());
  on("touchstart", (e) => e.preventDefault()); // no synthesised mouse events, no double-tap zoom
  on("keydown", (e) => {
    if ((e.key === "Enter" || e.key === " ") && !e.repeat && !button.disabled) {
      e.preventDefault();
      e.stopPropagation();
      action(e);
    }
  });
}

/** The pointer event lies within the button's box [CSS px]. */
function inside(button, e) {
  const r = button.getBoundingClientRect();
  return e.clientX >= r.left && e.clientX <= r.right && e.clientY >= r.top && e.clientY <= r.bottom;
}
