// Hand input from pointer events (mouse, touch, pen): the pointer's ray meets the table
// plane z = 0; pressed = the hand down at the task's contact height, released = lifted.
const LIFT_M = 0.10; // a lifted hand, well above contact height (m)
const MIN_GAP_MS = 1000 / 120; // at most 120 samples a second from pointer moves
const KEEPALIVE_MS = 50; // a still hand is re-sent so the task keeps seeing it

export class PointerHand {
  /** scene: a TableScene; send(p, vel, tEventMs) publishes one sample. */
  constructor(canvas, scene, send) {
    this.scene = scene;
    this.send = send;
    this.pos = null; // [x, y] on the table, m
    this.down = false;
    this.enabled = false;
    this.last = null; // {t, p} of the last sample sent (ms, m)
    this.vel = [0, 0, 0];
    this.skip = null; // (event) => true to leave an event out (the benchmark's echo turns)
    const move = (e) => this._pointer(e);
    canvas.addEventListener("pointermove", move);
    canvas.addEventListener("pointerdown", (e) => { canvas.setPointerCapture?.(e.pointerId); this.down = true; this._pointer(e, true); });
    canvas.addEventListener("pointerup", (e) => { this.down = false; this._pointer(e, true); });
    canvas.addEventListener("pointercancel", (e) => { this.down = false; this._pointer(e, true); });
  }

  height() {
    if (this.z !== undefined && this.z !== null) return this.z;
    const lay = this.scene.layout;
    const contact = lay ? lay.contact_height : 0.03;
    return this.down ? contact * 0.5 : LIFT_M;
  }

  clamp(x, y) {
    const lay = this.scene.layout || { length: 1.65, width: 0.836 };
    const m = 0.25; // stay inside what the node accepts (it allows 0.3 m round the table)
    return [Math.min(lay.length / 2 + m, Math.max(-lay.length / 2 - m, x)), Math.min(lay.width + m, Math.max(-m, y))];
  }

  _pointer(e, force = false) {
    const hit = this.scene.screenToTable(e.clientX, e.clientY);
    if (!hit) return;
    this.pos = this.clamp(hit.x, hit.y);
    if (!this.enabled || (this.skip && this.skip(e))) return;
    const now = performance.now();
    if (!force && this.last && now - this.last.t < MIN_GAP_MS) return;
    this._emit(now, e.timeStamp);
  }

  _emit(now, tEvent) {
    const p = [this.pos[0], this.pos[1], this.height()];
    if (this.last) {
      const dt = (now - this.last.t) / 1000;
      if (dt > 1e-3) {
        // Finite difference, lightly smoothed; a stale previous sample means "was still".
        const raw = dt > 0.2 ? [0, 0, 0] : p.map((v, i) => (v - this.last.p[i]) / dt);
        this.vel = this.vel.map((v, i) => 0.5 * v + 0.5 * raw[i]);
      }
    }
    const speed = Math.hypot(...this.vel);
    if (speed > 8) this.vel = this.vel.map((v) => (v * 8) / speed);
    this.last = { t: now, p };
    this.send(p, this.vel, tEvent); // tEvent: the pointer event's time (ms), null for a keep-alive
  }

  /** A hand from elsewhere (WebXR): table frame p (m), its own height, pressed or not. */
  external(p, pressed, now) {
    this.pos = this.clamp(p[0], p[1]);
    this.down = pressed;
    this.z = Math.min(0.5, Math.max(0, p[2])); // inside what the node accepts
    if (this.enabled && (!this.last || now - this.last.t >= MIN_GAP_MS)) this._emit(now, null);
  }

  /** Call once per display frame: keeps a still hand alive. */
  tick(now) {
    if (this.enabled && this.pos && (!this.last || now - this.last.t >= KEEPALIVE_MS)) this._emit(now, null);
  }

  /** Where the page draws the person's own hand (m), or null. */
  hand() { return this.pos ? [this.pos[0], this.pos[1], this.height()] : null; }
}
