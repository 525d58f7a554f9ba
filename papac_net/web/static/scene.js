// The 3D view of the table (three.js), in the table frame of docs/keys.md: x along the
// length (origin at the centre), y across (0 at side A's edge), z up; metres.
import * as THREE from "three";

export const TABLE_COLOUR = 0xc8a46e;
// The five shipped targets' shades; a layout may name any CSS colour or #rrggbb beyond them.
const NAMED = { red: 0xd83a3a, yellow: 0xf2d23c, green: 0x3fae4f, blue: 0x3a6fd8, purple: 0x9a4fd0 };
const MODE_COLOUR = { tracking: 0x4caf50, slowed: 0xffb300, protective_stop: 0xe53935, watchdog_stop: 0xe53935 };

export class TableScene {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
    this.pixelRatio = window.devicePixelRatio || 1;
    this.renderer.setPixelRatio(this.pixelRatio);
    this._frames = { n: 0, t0: performance.now() };
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1d2228);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.01, 20);
    this.camera.up.set(0, 0, 1);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(0.5, 0.3, 2);
    this.scene.add(sun);
    this.topDown = false;
    this.side = "B";
    this.layout = null;
    this.group = new THREE.Group();
    this.scene.add(this.group);
    this.plane = new THREE.Plane(new THREE.Vector3(0, 0, 1), 0);
    this.raycaster = new THREE.Raycaster();
    this._makeMovers();
    this.resize();
    window.addEventListener("resize", () => this.resize());
  }

  _makeMovers() {
    const disc = new THREE.Mesh(new THREE.CylinderGeometry(1, 1, 0.012, 40), new THREE.MeshStandardMaterial({ color: 0xf4f4f4 }));
    disc.rotation.x = Math.PI / 2; // the cylinder's axis along z
    disc.visible = false;
    this.disc = disc;
    this.discRing = new THREE.Mesh(new THREE.RingGeometry(1.05, 1.3, 40), new THREE.MeshBasicMaterial({ color: 0xffd54f, side: THREE.DoubleSide }));
    this.discRing.visible = false;
    this.target = new THREE.Mesh(new THREE.RingGeometry(1.0, 1.35, 40), new THREE.MeshBasicMaterial({ color: 0xffffff, side: THREE.DoubleSide }));
    this.target.visible = false;
    this.human = new THREE.Mesh(new THREE.SphereGeometry(0.03, 24, 16), new THREE.MeshStandardMaterial({ color: 0x42a5f5 }));
    this.agent = new THREE.Mesh(new THREE.SphereGeometry(0.03, 24, 16), new THREE.MeshStandardMaterial({ color: 0xef6c00 }));
    this.human.visible = this.agent.visible = false;
    this.ring = new THREE.Mesh(new THREE.RingGeometry(0.07, 0.085, 48), new THREE.MeshBasicMaterial({ color: 0x4caf50, side: THREE.DoubleSide }));
    this.ring.visible = false;
    this.scene.add(this.disc, this.discRing, this.target, this.human, this.agent, this.ring);
  }

  setLayout(layout) {
    const lay = layout.layout;
    this.layout = lay;
    this.group.clear();
    const top = new THREE.Mesh(new THREE.PlaneGeometry(lay.length, lay.width), new THREE.MeshBasicMaterial({ color: TABLE_COLOUR }));
    top.position.set(0, lay.width / 2, 0);
    this.group.add(top);
    const edge = new THREE.Mesh(
      new THREE.BoxGeometry(lay.length, lay.width, 0.04),
      new THREE.MeshStandardMaterial({ color: 0x8a6a3e }),
    );
    edge.position.set(0, lay.width / 2, -0.0205);
    this.group.add(edge);
    lay.target_y.forEach((y, i) => {
      const name = (lay.target_colours || [])[i];
      const m = new THREE.Mesh(new THREE.CircleGeometry(lay.target_radius, 32), new THREE.MeshBasicMaterial({ color: NAMED[name] ?? (name ? new THREE.Color(name).getHex() : 0xffffff) }));
      m.position.set(lay.target_x, y, 0.001);
      this.group.add(m);
    });
    for (const s of ["side_A", "side_B"]) {
      const side = lay[s];
      if (!side) continue;
      const r = new THREE.Mesh(new THREE.PlaneGeometry(side.rest_size[0], side.rest_size[1]), new THREE.MeshBasicMaterial({ color: 0xb8925c }));
      r.position.set(side.rest_centre[0], side.rest_centre[1], 0.0005);
      this.group.add(r);
    }
    this.disc.scale.set(lay.disc_radius, 1, lay.disc_radius);
    this.discRing.scale.setScalar(lay.disc_radius);
    this.target.scale.setScalar(lay.target_radius);
    this.placeCamera();
  }

  setSide(side) {
    if (side !== this.side) { this.side = side; this.placeCamera(); }
  }

  toggleView() { this.topDown = !this.topDown; this.placeCamera(); return this.topDown; }

  placeCamera() {
    const lay = this.layout || { length: 1.65, width: 0.836 };
    const near = this.side === "A" ? -1 : 1; // the participant's edge: y = 0 (A) or width (B)
    const cy = lay.width / 2;
    if (this.topDown) {
      this.camera.position.set(0, cy, 2.3);
      this.camera.up.set(0, -near, 0); // the participant's edge at the bottom of the screen
    } else {
      this.camera.position.set(0, cy + near * (lay.width / 2 + 1.25), 1.05);
      this.camera.up.set(0, 0, 1);
    }
    this.camera.lookAt(0, cy, 0);
    this.camera.updateMatrixWorld();
  }

  resize() {
    const w = this.canvas.clientWidth || window.innerWidth, h = this.canvas.clientHeight || window.innerHeight;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
  }

  /** Table metres -> page pixels (CSS px), for the table plane z = 0. */
  tableToScreen(x, y, z = 0) {
    const v = new THREE.Vector3(x, y, z).project(this.camera);
    const r = this.canvas.getBoundingClientRect();
    return { x: r.left + ((v.x + 1) / 2) * r.width, y: r.top + ((1 - v.y) / 2) * r.height };
  }

  /** Page pixels -> the point of the table plane z = 0 under them, or null. */
  screenToTable(px, py) {
    const r = this.canvas.getBoundingClientRect();
    const ndc = new THREE.Vector2(((px - r.left) / r.width) * 2 - 1, 1 - ((py - r.top) / r.height) * 2);
    this.raycaster.setFromCamera(ndc, this.camera);
    const hit = new THREE.Vector3();
    return this.raycaster.ray.intersectPlane(this.plane, hit) ? { x: hit.x, y: hit.y } : null;
  }

  /** Draw one state: task state (docs/keys.md task/state), hands, bridge. */
  update(view) {
    const st = view.state;
    const disc = st && st.disc;
    this.disc.visible = !!disc;
    this.discRing.visible = false;
    if (disc) {
      this.disc.position.set(disc.p[0], disc.p[1], Math.max(0.006, disc.p[2] + 0.006));
      const held = !!disc.holder, passed = !held && !!disc.passed_by;
      this.disc.material.color.setHex(held ? (disc.holder === view.agent ? 0xffcc80 : 0x90caf9) : 0xf4f4f4);
      if (passed) { this.discRing.visible = true; this.discRing.position.set(disc.p[0], disc.p[1], 0.002); }
    }
    const target = st && st.target;
    this.target.visible = !!target;
    if (target) this.target.position.set(target.p[0], target.p[1], 0.002);
    const human = view.humanHand;
    this.human.visible = !!human;
    if (human) this.human.position.set(human[0], human[1], human[2] + 0.03);
    const agent = view.agentHand;
    this.agent.visible = !!agent;
    if (agent) this.agent.position.set(agent[0], agent[1], agent[2] + 0.03);
    const bridge = view.bridge;
    this.ring.visible = !!(bridge && agent);
    if (this.ring.visible) {
      this.ring.position.set(agent[0], agent[1], 0.003);
      this.ring.material.color.setHex(MODE_COLOUR[bridge.mode] ?? 0xffffff);
    }
  }

  render() {
    this.renderer.render(this.scene, this.camera);
    this._adapt(performance.now());
  }

  // A slow renderer (software WebGL, a busy machine) starves the page's input and socket
  // handling: below ~40 frames a second, draw fewer pixels (down to a third per axis).
  _adapt(now) {
    const f = this._frames;
    if (++f.n < 30) return;
    const fps = (1000 * f.n) / (now - f.t0);
    f.n = 0; f.t0 = now;
    if (fps < 40 && this.pixelRatio > 0.34) {
      this.pixelRatio = Math.max(0.33, this.pixelRatio * 0.75);
      this.renderer.setPixelRatio(this.pixelRatio);
      this.resize();
    }
  }
}
