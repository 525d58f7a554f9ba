// papac web: the page.  One WebSocket to the node: frames (task state, hands, bridge,
// events) at the display rate; a player also sends hand samples.
import { TableScene } from "./scene.js";
import { PointerHand } from "./input.js";
import { Results } from "./results.js";
import { XRHand } from "./xr.js";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const token = params.get("token");
const wantPlay = !!token && params.get("watch") === null;

const scene = new TableScene($("view"));
const view = { state: null, agent: "papac", actor: "human", agentHand: null, humanHand: null, bridge: null };
let ws = null, connected = false, role = "spectator", results = null, stateFrames = 0, lastSeq = -1, away = false;
let sampleId = 0;
const bench = { hand: [], echo: [], sent: new Map(), echoSent: new Map() };

function send(obj) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(obj)); }

const hand = new PointerHand($("view"), scene, (p, vel, tEvent) => {
  const id = sampleId++;
  if (tEvent !== null && bench.sent.size < 100000) bench.sent.set(id, tEvent);
  send({ type: "hand", id, p, vel });
});
if (params.get("bench") !== null) {
  // Benchmark: pointer moves alternate between a hand sample and an echo, same socket.
  let turn = 0;
  hand.skip = (e) => {
    if (e.type !== "pointermove") return false;
    turn ^= 1;
    if (turn) echo(e.timeStamp);
    return turn === 1;
  };
}
const xr = new XRHand(scene, $("xr"), (text) => { $("msg").textContent = text; });

function setAway(a) {
  if (role !== "player" || a === away) return;
  away = a;
  hand.enabled = !a;
  send({ type: a ? "away" : "back" });
}
document.addEventListener("visibilitychange", () => setAway(document.visibilityState !== "visible"));
window.addEventListener("blur", () => setAway(true));
window.addEventListener("focus", () => setAway(false));

function onFrame(f) {
  view.state = f.state;
  view.agentHand = f.agent_hand;
  view.bridge = f.bridge;
  view.agentState = f.agent_state;
  if (f.state && f.state.seq !== lastSeq) { lastSeq = f.state.seq; stateFrames++; }
  for (const ev of f.events || []) results.add(ev);
  if ((f.events || []).length) results.render();
  const st = f.state;
  if (st) {
    const side = st.sides && st.sides[view.actor];
    if (side) scene.setSide(side);
    const n = st.trials_total || 0, done = st.trials_completed || 0;
    $("trial").textContent = st.phase === "done" ? `session over: ${done} of ${n} trials` : `trial ${st.trial + 1} of ${n} (${st.phase})`;
    $("progress").firstElementChild.style.width = n ? `${(100 * done) / n}%` : "0";
    const holder = st.disc && st.disc.holder;
    if (holder) $("picked").textContent = `picked up: ${holder === view.agent ? "PAPAc" : holder === view.actor ? "you / " + view.actor : holder}`;
    const mine = st.hands && st.hands[view.actor];
    if (role !== "player") view.humanHand = mine || null;
  }
  const b = f.bridge;
  $("bridge").textContent = b ? `bridge: ${b.mode.replace("_", " ")}, separation ${b.separation_m.toFixed(2)} m` : "";
}

function connect() {
  const q = wantPlay ? `?role=player&token=${encodeURIComponent(token)}` : "";
  ws = new WebSocket(`ws://${location.host}/ws${q}`);
  ws.onopen = () => { connected = true; $("conn").textContent = "connected"; };
  ws.onclose = (e) => {
    connected = false;
    hand.enabled = false;
    $("conn").textContent = `disconnected${e.reason ? ": " + e.reason : ""}`;
    if (e.code !== 4409) setTimeout(connect, 1000);
  };
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type === "frame") onFrame(m);
    else if (m.type === "sp") {
      const t0 = bench.sent.get(m.id);
      if (t0 !== undefined) { bench.sent.delete(m.id); bench.hand.push(performance.now() - t0); }
    } else if (m.type === "echo") {
      const t0 = bench.echoSent.get(m.id);
      if (t0 !== undefined) { bench.echoSent.delete(m.id); bench.echo.push(performance.now() - t0); }
    } else if (m.type === "hello") {
      role = m.role; view.agent = m.agent; view.actor = m.actor;
      $("role").textContent = role === "player" ? `(you are ${m.actor})` : "(watching)";
      $("help").textContent = role === "player" ? "move over the table; press to put the hand down, release to lift" : "";
      scene.setLayout(m.layout);
      results = new Results($("results"), m.agent, m.paper);
      results.render();
      hand.enabled = role === "player" && !away;
    } else if (m.type === "layout") scene.setLayout(m.layout);
    else if (m.type === "refused") $("msg").textContent = m.reason;
  };
}

$("toggle").onclick = () => { $("toggle").textContent = scene.toggleView() ? "participant's view" : "top-down view"; };

/** Benchmark helper: an echo stamped with a pointer event's time (ms). */
function echo(tEvent) { const id = sampleId++; bench.echoSent.set(id, tEvent); send({ type: "echo", id }); }

scene.renderer.setAnimationLoop((now, frame) => {
  const x = xr.frame(frame);
  if (x && role === "player" && !away) hand.external(x.p, x.pressed, performance.now());
  hand.tick(performance.now());
  if (role === "player") view.humanHand = hand.hand();
  scene.update(view);
  scene.render();
});

window.papac = Object.freeze({
  get connected() { return connected; },
  get state() { return view.state; },
  get role() { return role; },
  get stateFrames() { return stateFrames; },
  get agentState() { return view.agentState; },
  get bridge() { return view.bridge; },
  get topDown() { return scene.topDown; },
  tableToScreen: (x, y) => scene.tableToScreen(x, y),
  benchmark: Object.freeze({
    echo,
    results: () => ({ hand: bench.hand.slice(), echo: bench.echo.slice() }),
  }),
});
connect();
