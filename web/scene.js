// The physics backend's scene on the page (docs/protocol.md: `scene_reset`, `state.scene`): a Reset
// scene button, shown only while the server's state carries a scene (the mujoco backend), and
// the sentence naming the objects that fell off the table (`state.scene.detail`), shown as long
// as the server says so. The button acts on its own pointer events (press.js), so it works
// while another finger holds the interlock; a reset needs no interlock (it moves no robot).

import { send as build } from "./messages.js";
import { onPress } from "./press.js";

export class SceneControl {
  /**
   * @param {HTMLElement} panel shown only when there is a scene
   * @param {HTMLButtonElement} button the Reset scene button
   * @param {HTMLElement} line where the fallen-object sentence goes
   * @param {(message: object) => boolean} send sends a controller message
   */
  constructor(panel, button, line, send) {
    this.panel = panel;
    this.line = line;
    this.panel.hidden = true;
    onPress(button, () => send(build.sceneReset()));
  }

  /** Show the scene part of a `state` frame (`scene` null: no scene, the panel hides). */
  update(scene) {
    this.panel.hidden = !scene;
    const detail = (scene && scene.detail) || "";
    if (this.line.textContent !== detail) this.line.textContent = detail;
  }
}
