// The 3D view panel: viser's client in an iframe of the same origin (`welcome.viewer_url`).
// The frame shares this page's main thread, so its cost must not delay touches and dead-man
// heartbeats (docs/protocol.md "The page"): under software GL (no GPU: SwiftShader, llvmpipe) the
// view draws at pixel ratio 0.35 and pauses while the interlock is held (viewer-pace.js,
// loaded first in viser's page); with a GPU it draws as viser does. A hidden view costs
// nothing (the frame is unloaded).

const GPU = { dpr: null, pauseWhileHeld: false };
const SOFTWARE = { dpr: 0.35, pauseWhileHeld: true };
// viser's client switches to its phone layout below 576 px; a narrower panel shows it at
// MIN_W px, scaled down.
const MIN_W = 640;

/** The WebGL renderer draws in software (no GPU). */
export function softwareGL() {
  try {
    const gl = document.createElement("canvas").getContext("webgl");
    if (!gl) return true;
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    const renderer = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
    const lose = gl.getExtension("WEBGL_lose_context");
    if (lose) lose.loseContext();
    return /swiftshader|llvmpipe|softpipe|software/i.test(renderer);
  } catch {
    return true;
  }
}

export class ViewerPanel {
  constructor(panel, frame, off, button, store) {
    this.panel = panel;
    this.frame = frame;
    this.off = off;
    this.button = button;
    this.store = store;
    this.url = null;
    this.known = false;
    this.isHeld = false;
    const software = softwareGL();
    this.cost = software ? SOFTWARE : GPU;
    // Shown by default on wide screens with a GPU; under software GL its first load alone
    // stalls the page for seconds, so there it waits for the 3D button.
    const wide = window.innerWidth > 820 && !software;
    this.shown = store.get("viewer", wide ? "shown" : "hidden") === "shown";
    new ResizeObserver(() => this._fit()).observe(panel);
    frame.addEventListener("load", () => this._pace());
    this._render();
  }

  /** The server's `viewer_url` (null: no 3D view on this server). */
  setUrl(url) {
    this.url = url;
    this.known = true;
    this._render();
  }

  toggle() {
    this.shown = !this.shown;
    this.store.set("viewer", this.shown ? "shown" : "hidden");
    this._render();
  }

  /** The interlock is held (true) or released: under software GL the view pauses meanwhile. */
  held(isHeld) {
    this.isHeld = isHeld;
    this._pace();
  }

  _src() {
    if (!this.cost.dpr) return this.url;
    return `${this.url}${this.url.includes("?") ? "&" : "?"}fixedDpr=${this.cost.dpr}`;
  }

  _pace() {
    try {
      const pace = this.frame.contentWindow && this.frame.contentWindow.mtrcPace;
      if (pace) pace.paused = this.isHeld && this.cost.pauseWhileHeld;
    } catch { /* not loaded yet */ }
  }

  _render() {
    this.panel.classList.toggle("hidden", !this.shown);
    this.button.setAttribute("aria-pressed", String(this.shown));
    if (this.shown && this.url) {
      const src = this._src();
      if (this.frame.getAttribute("src") !== src) this.frame.src = src;
      this.frame.hidden = false;
      this.off.hidden = true;
    } else {
      this.frame.hidden = true;
      this.frame.removeAttribute("src");
      this.off.hidden = false;
      this.off.textContent = this.known && !this.url ? "3D view off on this server" : "3D view hidden";
    }
    this._fit();
  }

  _fit() {
    const w = this.panel.clientWidth;
    const h = this.panel.clientHeight;
    const scale = w > 0 && w < MIN_W ? w / MIN_W : 1;
    this.frame.style.width = `${w / scale}px`;
    this.frame.style.height = `${h / scale}px`;
    this.frame.style.transform = scale === 1 ? "" : `scale(${scale})`;
  }
}
