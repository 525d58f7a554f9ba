// The paper's results table, computed on the page from the task's events.
export class Results {
  constructor(el, agent, paper) { this.el = el; this.agent = agent; this.paper = paper || {}; this.trials = new Map(); }

  add(ev) {
    if (!["trial_start", "pick", "pass", "complete", "abandon"].includes(ev.kind) || ev.trial < 0) return;
    let t = this.trials.get(ev.trial);
    if (!t) { t = { start: null, first: null, passes: [], end: null, done: false }; this.trials.set(ev.trial, t); }
    if (ev.kind === "trial_start") t.start = ev.t;
    if (ev.kind === "pick" && t.first === null) t.first = ev.actor;
    if (ev.kind === "pass") t.passes.push(ev.actor);
    if (ev.kind === "complete") { t.end = ev.t; t.done = true; }
    if (ev.kind === "abandon") t.end = ev.t;
  }

  summary() {
    const ended = [...this.trials.values()].filter((t) => t.end !== null && t.first !== null);
    const byAgent = ended.filter((t) => t.first === this.agent);
    const passed = byAgent.filter((t) => t.passes.includes(this.agent));
    const times = ended.filter((t) => t.done && t.start !== null).map((t) => t.end - t.start);
    const mean = times.length ? times.reduce((a, b) => a + b, 0) / times.length : NaN;
    const sd = times.length > 1 ? Math.sqrt(times.reduce((a, b) => a + (b - mean) ** 2, 0) / (times.length - 1)) : NaN;
    return {
      trials: ended.length,
      pick_share: ended.length ? byAgent.length / ended.length : NaN,
      pass_rate: byAgent.length ? passed.length / byAgent.length : NaN,
      time_mean: mean, time_sd: sd,
    };
  }

  render() {
    const s = this.summary();
    const pct = (x) => (Number.isFinite(x) ? `${Math.round(100 * x)}%` : "n/a");
    const sec = (m, sd) => (Number.isFinite(m) ? `${m.toFixed(2)} s` + (Number.isFinite(sd) ? ` (SD ${sd.toFixed(2)})` : "") : "n/a");
    const p = this.paper;
    const paper = (key, fmt) => (p[key] ? [fmt(p[key][0], p[key][1]), fmt(p[key][2], p[key][3])] : ["", ""]);
    const share = (m, sd) => `${pct(m)} (SD ${pct(sd)})`;
    const rows = [
      ["PAPAc picked up first", ...paper("pick_share", share), pct(s.pick_share)],
      ["passes when it picked first", ...paper("pass_rate", share), pct(s.pass_rate)],
      ["trial time", ...paper("trial_time_s", sec), sec(s.time_mean, s.time_sd)],
    ];
    this.el.innerHTML =
      `<table><tr><th>measure</th><th>human-human</th><th>PAPAc-human</th><th>this session (${s.trials})</th></tr>` +
      rows.map((r) => `<tr>${r.map((c) => `<td>${c}</td>`).join("")}</tr>`).join("") + "</table>";
  }
}
