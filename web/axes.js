// The axis screen (seed 4.1.5, 5.2.3): one widget per joint, target in bold over measured
// (degrees), the background coloured by the tracking error |measured - target|: green up to
// 0.5 deg, yellow up to 2.5 deg, red beyond. Holding + or - moves the axis at constant speed
// (`axis {joint, velocity}`), letting go sends velocity 0; the buttons follow their own
// pointer events, so they work while another finger holds the interlock. The joints come from
// the server's `welcome`: one coupled to another on the real hand (`coupled_to`, a finger's J1)
// or not controllable is greyed out.

import { send } from "./messages.js";

const DEG = 180 / Math.PI;

/** The colour class for a tracking error [deg]. */
export function trackingClass(errorDeg) {
  if (!Number.isFinite(errorDeg)) return "unknown";
  if (errorDeg <= 0.5) return "green";
  if (errorDeg <= 2.5) return "yellow";
  return "red";
}

export class AxesScreen {
  /**
   * @param {HTMLElement} grid where the widgets go
   * @param {(message: object) => boolean} send
   * @param {() => number} jogFraction the fraction of an axis's maximum speed for + and -
   */
  constructor(grid, send, jogFraction) {
    this.grid = grid;
    this.send = send;
    this.jogFraction = jogFraction;
    this.widgets = new Map();
    this.moving = null;
  }

  /** Build the widgets from the welcome's joints. */
  build(joints) {
    this.grid.replaceChildren();
    this.widgets.clear();
    for (const joint of joints) {
      const coupled = joint.coupled_to != null || joint.controllable === false;
      const el = document.createElement("div");
      el.className = "axis unknown" + (coupled ? " coupled" : "");
      el.dataset.testid = `axis-${joint.name}`;
      el.setAttribute("data-testid", `axis-${joint.name}`);
      el.innerHTML =
        `<h3>${joint.name}</h3>` +
        `<button class="minus" data-testid="axis-${joint.name}-minus" aria-label="${joint.name} minus">−</button>` +
        `<div class="values"><b class="target">–</b><span class="measured">–</span></div>` +
        `<button class="plus" data-testid="axis-${joint.name}-plus" aria-label="${joint.name} plus">+</button>`;
      if (!coupled) {
        this._hold(el.querySelector(".minus"), joint, -1);
        this._hold(el.querySelector(".plus"), joint, +1);
      }
      this.grid.append(el);
      this.widgets.set(joint.name, {
        el,
        target: el.querySelector(".target"),
        measured: el.querySelector(".measured"),
        cls: "unknown",
      });
    }
  }

  _hold(button, joint, sign) {
    let pointer = null;
    const start = (e) => {
      e.preventDefault();
      if (pointer !== null) return;
      pointer = e.pointerId;
      try { button.setPointerCapture(e.pointerId); } catch { /* gone */ }
      button.classList.add("pressed");
      if (this.moving && this.moving !== joint.name) this.stopMoving();
      if (this.send(send.axis(joint.name, sign * joint.max_velocity * this.jogFraction()))) {
        this.moving = joint.name;
      }
    };
    const stop = (e) => {
      if (e.pointerId !== pointer) return;
      pointer = null;
      button.classList.remove("pressed");
      if (this.moving !== joint.name) return;
      this.moving = null;
      this.send(send.axis(joint.name, 0));
    };
    button.addEventListener("pointerdown", start, { passive: false });
    button.addEventListener("pointerup", stop);
    button.addEventListener("pointercancel", stop);
    button.addEventListener("lostpointercapture", stop);
    button.addEventListener("touchstart", (e) => e.preventDefault(), { passive: false });
    button.addEventListener("contextmenu", (e) => e.preventDefault());
  }

  /** Stop a constant-speed move in progress (interlock released, page hidden). */
  stopMoving() {
    if (this.moving) {
      this.send(send.axis(this.moving, 0));
      this.moving = null;
    }
  }

  /** Show a state's joints. */
  update(joints) {
    if (!joints) return;
    const { names, target, measured } = joints;
    for (let i = 0; i < names.length; i++) {
      const w = this.widgets.get(names[i]);
      if (!w) continue;
      const t = target[i];
      const m = measured[i];
      w.target.textContent = t == null ? "–" : `${(t * DEG).toFixed(1)}°`;
      w.measured.textContent = m == null ? "–" : `${(m * DEG).toFixed(1)}°`;
      const cls = t == null || m == null ? "unknown" : trackingClass(Math.abs(m - t) * DEG);
      if (cls !== w.cls) {
        w.el.classList.replace(w.cls, cls);
        w.cls = cls;
      }
    }
  }
}
