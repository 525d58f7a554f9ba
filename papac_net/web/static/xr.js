// WebXR (immersive-vr): a controller's grip (or the index fingertip of a tracked hand) is
// the person's hand.  Calibration, once per session: touch the table's near-left corner
// and press the trigger (or pinch), then the near-right corner.  The two points fix the
// table frame in the headset's space (docs/web.md); from then on the pose is a hand sample.
// Pressed = trigger held or the hand within the contact height of the table top.

export class XRHand {
  constructor(scene, button, onStatus) {
    this.scene = scene;
    this.button = button;
    this.onStatus = onStatus;
    this.session = null;
    this.corners = [];
    this.pose = null; // latest XR-space position [x, y, z]
    this.select = false;
    this.map = null; // {a: [x, y, z], rot: rad, origin: [x, y]}
    if (navigator.xr && navigator.xr.isSessionSupported) {
      navigator.xr.isSessionSupported("immersive-vr").then((ok) => {
        if (ok) { button.hidden = false; button.onclick = () => this.start(); }
      }).catch(() => {});
    }
  }

  nearCorners() {
    const lay = this.scene.layout;
    const L = lay.length / 2, W = lay.width;
    // Seen from the participant's side: on B (y = W) facing -y the right hand is -x.
    return this.scene.side === "A" ? [[-L, 0], [L, 0]] : [[L, W], [-L, W]];
  }

  async start() {
    const r = this.scene.renderer;
    r.xr.enabled = true;
    this.session = await navigator.xr.requestSession("immersive-vr", { optionalFeatures: ["hand-tracking"] });
    await r.xr.setSession(this.session);
    this.corners = [];
    this.map = null;
    this.onStatus("VR: touch the table's near-left corner and press the trigger");
    this.session.addEventListener("selectstart", () => { this.select = true; this._calibrate(); });
    this.session.addEventListener("selectend", () => { this.select = false; });
    this.session.addEventListener("end", () => { this.session = null; r.xr.enabled = false; this.onStatus(""); });
  }

  _calibrate() {
    if (this.map || !this.pose) return;
    this.corners.push(this.pose.slice());
    if (this.corners.length === 1) { this.onStatus("VR: now the near-right corner"); return; }
    const [a, b] = this.corners;
    const [la, lb] = this.nearCorners();
    // XR: y up; (x, -z) is a right-handed horizontal frame, like the table's (x, y).
    const hxr = Math.atan2(-(b[2] - a[2]), b[0] - a[0]);
    const htab = Math.atan2(lb[1] - la[1], lb[0] - la[0]);
    this.map = { a, rot: htab - hxr, origin: la };
    this.select = false;
    this.onStatus("VR: calibrated");
  }

  /** The XR-space pose -> table frame [x, y, z] (m), or null before calibration. */
  toTable(q) {
    const m = this.map;
    if (!m) return null;
    const dx = q[0] - m.a[0], dy = -(q[2] - m.a[2]);
    const c = Math.cos(m.rot), s = Math.sin(m.rot);
    return [m.origin[0] + c * dx - s * dy, m.origin[1] + s * dx + c * dy, q[1] - m.a[1]];
  }

  /** Per XR frame: read the first input source's pose; returns {p, pressed} or null. */
  frame(frame) {
    if (!this.session || !frame) return null;
    const space = this.scene.renderer.xr.getReferenceSpace();
    for (const src of this.session.inputSources) {
      let pose = null;
      if (src.hand) {
        const tip = src.hand.get("index-finger-tip");
        pose = tip && frame.getJointPose ? frame.getJointPose(tip, space) : null;
      } else if (src.gripSpace) {
        pose = frame.getPose(src.gripSpace, space);
      }
      if (!pose) continue;
      const t = pose.transform.position;
      this.pose = [t.x, t.y, t.z];
      const p = this.toTable(this.pose);
      if (!p) return null;
      const contact = this.scene.layout.contact_height;
      return { p, pressed: this.select || p[2] <= contact };
    }
    return null;
  }
}
