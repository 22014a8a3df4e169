// What the touch area shows (seed 5.2.1, Fig. 5.3, and 5.2.2, Fig. 5.4/5.5):
// synergy screens: the centre cross, every pointer as a red circle, each gesture's centre as a
// small black circle joined to its pointers by black lines, an orange circle of the gesture's
// size, a yellow line in the direction of its orientation, and its values (px, rad) in text;
// fingertip screen: each finger with its link name, screen [px] and world [cm] coordinates,
// filled while present, hollow when lifted. The server reports a lifted fingertip without its
// pointer, so the overlay remembers which pointer each fingertip link had (`track`) and draws
// the hollow circle where that pointer was lifted.

const POINTER_R = 26;

export class Overlay {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.w = 0;
    this.h = 0;
    this.tipPointers = new Map(); // fingertip link -> the pointer id it had while present
  }

  /** Follow a state's fingertips: remember each link's pointer; forget removed links. */
  track(tips) {
    const links = new Set();
    for (const tip of tips) {
      links.add(tip.link);
      if (tip.pointer != null) this.tipPointers.set(tip.link, tip.pointer);
    }
    for (const link of this.tipPointers.keys()) if (!links.has(link)) this.tipPointers.delete(link);
  }

  /** The pointer id of a fingertip: its own, or (lifted) the one it had while present. */
  pointerOf(tip) {
    return tip.pointer != null ? tip.pointer : this.tipPointers.get(tip.link);
  }

  _fit() {
    const dpr = window.devicePixelRatio || 1;
    const r = this.canvas.getBoundingClientRect();
    const w = Math.round(r.width * dpr);
    const h = Math.round(r.height * dpr);
    if (this.canvas.width !== w || this.canvas.height !== h) {
      this.canvas.width = w;
      this.canvas.height = h;
    }
    this.w = r.width;
    this.h = r.height;
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  }

  /**
   * @param {string} kind what the active screen shows on the touch area: `gestures` (the
   *   synergy screens) or `fingertips` (index.html's tab `data-touch`)
   * @param {Map<number, {x, y, down}>} pointers local pointer positions
   * @param {object|null} state the latest server state
   */
  draw(kind, pointers, state) {
    this._fit();
    const ctx = this.ctx;
    ctx.clearRect(0, 0, this.w, this.h);
    if (kind === "gestures") {
      this._cross();
      this._gestures(state ? state.gestures || [] : [], pointers);
      for (const p of pointers.values()) if (p.down) this._pointer(p, "#e0302a", true);
    } else if (kind === "fingertips") {
      this._fingertips(state ? state.fingertips || [] : [], pointers);
    }
  }

  _cross() {
    const ctx = this.ctx;
    ctx.save();
    ctx.strokeStyle = "#9aa3ad";
    ctx.lineWidth = 1;
    ctx.setLineDash([6, 6]);
    ctx.beginPath();
    ctx.moveTo(this.w / 2, 0);
    ctx.lineTo(this.w / 2, this.h);
    ctx.moveTo(0, this.h / 2);
    ctx.lineTo(this.w, this.h / 2);
    ctx.stroke();
    ctx.restore();
  }

  _pointer(p, color, filled) {
    const ctx = this.ctx;
    ctx.beginPath();
    ctx.arc(p.x, p.y, POINTER_R, 0, 2 * Math.PI);
    ctx.lineWidth = 3;
    ctx.strokeStyle = color;
    ctx.stroke();
    if (filled) {
      ctx.fillStyle = "rgb(224 48 42 / 18%)";
      ctx.fill();
    }
  }

  _gestures(gestures, pointers) {
    const ctx = this.ctx;
    for (const g of gestures) {
      const [cx, cy] = g.center;
      ctx.save();
      if (g.locked) ctx.globalAlpha = 0.45;
      const r = g.size / 2; // size = twice the mean pointer distance: a diameter
      if (r > 0) {
        ctx.beginPath();
        ctx.arc(cx, cy, r, 0, 2 * Math.PI);
        ctx.strokeStyle = "#f08c00";
        ctx.lineWidth = 3;
        ctx.stroke();
      }
      // pointers joined to the centre
      ctx.strokeStyle = "#000";
      ctx.lineWidth = 1.5;
      for (const id of g.pointers) {
        const p = pointers.get(id);
        if (!p) continue;
        ctx.beginPath();
        ctx.moveTo(cx, cy);
        ctx.lineTo(p.x, p.y);
        ctx.stroke();
      }
      // orientation: clockwise from straight up, drawn over the lines
      if (r > 0) {
        ctx.beginPath();
        ctx.moveTo(cx, cy);
        ctx.lineTo(cx + r * Math.sin(g.orientation), cy - r * Math.cos(g.orientation));
        ctx.strokeStyle = "#f5d000";
        ctx.lineWidth = 4;
        ctx.stroke();
      }
      ctx.beginPath();
      ctx.arc(cx, cy, 6, 0, 2 * Math.PI);
      ctx.fillStyle = "#000";
      ctx.fill();
      const lines = [
        `c (${cx.toFixed(0)}, ${cy.toFixed(0)}) px`,
        `s ${g.size.toFixed(1)} px  o ${g.orientation.toFixed(3)} rad`,
        `${g.pointers.length} pointer${g.pointers.length === 1 ? "" : "s"}${g.locked ? " (settling)" : ""}`,
      ];
      this._text(lines, cx + 12, cy + 18);
      ctx.restore();
    }
  }

  _fingertips(tips, pointers) {
    for (const tip of tips) {
      const id = this.pointerOf(tip);
      const p = id == null ? null : pointers.get(id);
      if (!p) continue;
      if (tip.present) this._pointer(p, "#e0302a", true);
      else this._pointer(p, "#000", false);
      const world = tip.world
        ? `(${tip.world.map((v) => (v * 100).toFixed(1)).join(", ")}) cm`
        : "(–)";
      this._text([tip.link, `(${p.x.toFixed(0)}, ${p.y.toFixed(0)}) px`, world], p.x + POINTER_R + 6, p.y - 10);
    }
  }

  _text(lines, x, y) {
    const ctx = this.ctx;
    ctx.font = "13px ui-monospace, monospace";
    ctx.textBaseline = "top";
    const width = Math.max(...lines.map((l) => ctx.measureText(l).width));
    const left = Math.min(x, this.w - width - 8);
    ctx.fillStyle = "rgb(255 255 255 / 80%)";
    ctx.fillRect(left - 3, y - 2, width + 6, lines.length * 16 + 4);
    ctx.fillStyle = "#111";
    lines.forEach((line, i) => ctx.fillText(line, left, y + i * 16));
  }
}
