// The speed-scale control (an additive extension of docs/protocol.md: the `speed_scale` message and
// `state.speed_scale` {value, max}): buttons for a fraction of the server's configured
// axes.speed_scale, the most a page may ask for. The server's state marks the active button and
// shows the live value, so every page shows the same; slowing down works with the interlock
// released. Observers see the buttons disabled.

import { send } from "./messages.js";
import { onPress } from "./press.js";

export const FRACTIONS = [0.1, 0.25, 0.5, 1];

export class SpeedControl {
  /**
   * @param {HTMLElement} group where the buttons go
   * @param {HTMLElement} readout shows the live scale
   * @param {(message: object) => boolean} send sends a controller message
   */
  constructor(group, readout, send) {
    this.readout = readout;
    this.send = send;
    this.value = null;
    this.max = null;
    this.enabled = false;
    this.buttons = FRACTIONS.map((fraction) => {
      const button = document.createElement("button");
      button.type = "button";
      button.textContent = `${fraction * 100} %`;
      button.title = `${fraction * 100} % of the server's maximum speed scale`;
      button.setAttribute("aria-pressed", "false");
      onPress(button, () => this.choose(fraction));
      group.append(button);
      return { button, fraction };
    });
    this._render();
  }

  /** Ask for `fraction` of the configured maximum (exactly the maximum for 1). */
  choose(fraction) {
    if (!this.max) return;
    this.send(send.speedScale(fraction === 1 ? this.max : this.max * fraction));
  }

  /** Only the controller may change the scale. */
  setEnabled(enabled) {
    this.enabled = enabled;
    this._render();
  }

  /** Show a state's `speed_scale` ({value, max}; missing from servers without it). */
  update(scale) {
    if (!scale || (scale.value === this.value && scale.max === this.max)) return;
    this.value = scale.value;
    this.max = scale.max;
    this._render();
  }

  _render() {
    const known = typeof this.value === "number" && typeof this.max === "number" && this.max > 0;
    this.readout.textContent = known
      ? `${+((100 * this.value) / this.max).toFixed(1)} % (×${+this.value.toFixed(3)})`
      : "–";
    this.readout.title = known
      ? `axes.speed_scale now ${this.value}, at most ${this.max} (server configuration)`
      : "";
    for (const { button, fraction } of this.buttons) {
      button.disabled = !this.enabled || !known;
      const active = known && Math.abs(this.value - this.max * fraction) <= 1e-9 * this.max;
      button.setAttribute("aria-pressed", String(active));
    }
  }
}
