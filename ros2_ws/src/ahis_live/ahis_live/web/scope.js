// The rig's live scope: a Foxglove-protocol client (foxglove.sdk.v1) of the live_view
// node that draws scrolling traces on one canvas. Read-only: it subscribes, never
// publishes. Limit lines come from /config.json (ahis_common.limits on the server).
"use strict";

const SUBPROTOCOL = "foxglove.sdk.v1";
const CAPACITY = 1 << 14;
const GAP_S = 0.1;                 // samples further apart than this are not joined          // samples kept per trace (≥ 60 s at 100 Hz plus margin)
const COLORS = { roll: "#4fc3f7", bounce: "#9ccc65", left: "#ffb74d", right: "#ba68c8", dp: "#4dd0e1",
                 cmd: "#e6edf3", law: "#7d8590", moment: "#f06292", clamp: "#d29922", warn: "#9e7a1f",
                 trip: "#f85149", limit: "#ff7b72" };

class Trace {
  constructor(label, color, dashed = false) {
    this.label = label; this.color = color; this.dashed = dashed;
    this.t = new Float64Array(CAPACITY); this.v = new Float64Array(CAPACITY);
    this.n = 0; this.head = 0;       // ring buffer: head = next write index
  }
  push(t, v) {
    if (!Number.isFinite(v)) return;
    this.t[this.head] = t; this.v[this.head] = v;
    this.head = (this.head + 1) % CAPACITY; this.n = Math.min(this.n + 1, CAPACITY);
  }
  last() { return this.n ? this.v[(this.head - 1 + CAPACITY) % CAPACITY] : NaN; }
  lastTime() { return this.n ? this.t[(this.head - 1 + CAPACITY) % CAPACITY] : NaN; }
  *between(t0, t1) {               // samples with t0 <= t <= t1, oldest first
    for (let k = 0; k < this.n; k++) {
      const i = (this.head - this.n + k + CAPACITY) % CAPACITY;
      if (this.t[i] >= t0 && this.t[i] <= t1) yield i;
    }
  }
}

const state = {
  cfg: null, paused: false, windowS: 10, endT: NaN, channels: {}, subs: {}, decoders: {},
  samples: 0, decodeErrors: 0, spanS: 0, perTopic: {}, rateCount: {}, rates: {}, framesDrawn: 0, tracesDrawn: 0,
  safety: null, controller: null, progress: null,
};
window.ahisScope = state;          // the page's counters, for people and for the tests

const tr = {
  roll: new Trace("roll angle", COLORS.roll), bounce: new Trace("bounce", COLORS.bounce),
  left: new Trace("left", COLORS.left), right: new Trace("right", COLORS.right),
  dp: new Trace("left − right", COLORS.dp),
  cmd: new Trace("command", COLORS.cmd), law: new Trace("law, unclamped", COLORS.law, true),
  moment: new Trace("command", COLORS.moment),
};

function panels() {
  const c = state.cfg, ms = c.motor_speed_rpm, dp = c.differential_pressure_bar;
  const sym = (v) => [v, -v];
  return [
    { title: "Roll angle", unit: "mrad", traces: [tr.roll] },
    { title: "Bounce", unit: "mm", traces: [tr.bounce] },
    { title: "Circuit pressures", unit: "bar", traces: [tr.left, tr.right] },
    { title: "Differential pressure", unit: "bar", traces: [tr.dp],
      lines: [[sym(dp.warn), COLORS.warn, `warn ${pct(c.warn_fraction)}`],
              [sym(dp.trip), COLORS.trip, `trip ${pct(c.trip_fraction)}`], [sym(dp.limit), COLORS.limit, "limit"]],
      limit: dp.limit },
    { title: "Motor-speed command", unit: "rpm", traces: [tr.cmd, tr.law],
      lines: [[sym(ms.clamp), COLORS.clamp, "clamp"], [sym(ms.warn), COLORS.warn, `warn ${pct(c.warn_fraction)}`],
              [sym(ms.trip), COLORS.trip, `trip ${pct(c.trip_fraction)}`], [sym(ms.limit), COLORS.limit, "limit"]],
      limit: ms.limit, showLines: true },
    { title: "Roll moment", unit: "N·m", traces: [tr.moment] },
  ];
}
const pct = (f) => `${Math.round(f * 100)} %`;
const stampS = (h) => h.stamp.sec + h.stamp.nanosec * 1e-9;

// ------------------------------------------------------------------ messages -> traces
// Traces share the sample time of the 1 kHz streams (emulated seconds in lockstep, wall clock
// on the real rig). Status messages are stamped on the wall clock, so the control law's value
// is placed by its tick index instead: the latest LVDT sample ties a sequence to a time.
const tie = { seq: NaN, t: NaN };
function onMessage(topic, m) {
  const ch = state.cfg.channels;
  let t = m.header ? stampS(m.header) : NaN;
  let sampleTime = false;
  switch (topic) {
    case ch.lvdt:
      tr.roll.push(t, m.roll_angle_rad * 1e3); tr.bounce.push(t, m.bounce_m * 1e3);
      tie.seq = m.sequence; tie.t = t; sampleTime = true; break;
    case ch.pressure:
      tr.left.push(t, m.left_pa * 1e-5); tr.right.push(t, m.right_pa * 1e-5); tr.dp.push(t, m.differential_pa * 1e-5);
      sampleTime = true; break;
    case ch.motor_command: tr.cmd.push(t, m.motor_speed_rad_s * 60 / (2 * Math.PI)); sampleTime = true; break;
    case ch.controller_status:
      state.controller = m;
      if (Number.isFinite(tie.seq)) {
        tr.law.push(tie.t + (m.last_sequence - tie.seq) * state.cfg.tick_period_s,
                    m.unsaturated_command_rad_s * 60 / (2 * Math.PI));
      }
      break;
    case ch.disturbance_command: tr.moment.push(t, m.roll_moment_nm); sampleTime = true; break;
    case ch.safety_status: state.safety = m; followTripLevel(m); break;
    case ch.sweep_progress: state.progress = m; break;
  }
  if (sampleTime && Number.isFinite(t)) {
    state.endT = Number.isFinite(state.endT) ? Math.max(state.endT, t) : t;
    if (t < state.endT - 600) state.endT = t;       // the graph restarted with a new clock
  }
}

// The monitor's trip fraction is writable at run time: its status carries the levels in force,
// and the trip lines follow them (config.json has the installed fraction, for the first frames).
function followTripLevel(m) {
  const i = (m.names || []).indexOf("differential_pressure");
  if (i < 0 || !m.trip_levels || !(m.limits[i] > 0)) return;
  const f = m.trip_levels[i] / m.limits[i];
  const c = state.cfg;
  if (!Number.isFinite(f) || Math.abs(f - c.trip_fraction) < 1e-9) return;
  c.trip_fraction = f;
  c.motor_speed_rpm.trip = f * c.motor_speed_rpm.limit;
  c.differential_pressure_bar.trip = f * c.differential_pressure_bar.limit;
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/`, [SUBPROTOCOL]);
  ws.binaryType = "arraybuffer";
  const conn = document.getElementById("conn");
  ws.onopen = () => { conn.textContent = "connected"; conn.className = "pill ok"; };
  ws.onclose = () => {
    conn.textContent = "disconnected — retrying"; conn.className = "pill trip";
    state.subs = {}; state.channels = {};
    setTimeout(connect, 2000);
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") return onControl(ws, JSON.parse(ev.data));
    const view = new DataView(ev.data);
    if (view.getUint8(0) !== 1) return;                 // 1 = message data
    const sub = state.subs[view.getUint32(1, true)];
    if (!sub) return;
    try {
      onMessage(sub.topic, sub.decode(new Uint8Array(ev.data, 13)));
    } catch (err) {
      console.error(`cannot decode ${sub.topic}: ${err}`);
      state.decodeErrors += 1;
      return;
    }
    state.samples += 1;
    state.perTopic[sub.topic] = (state.perTopic[sub.topic] || 0) + 1;
    state.rateCount[sub.topic] = (state.rateCount[sub.topic] || 0) + 1;
  };
}

function onControl(ws, msg) {
  if (msg.op !== "advertise") return;
  const wanted = new Set(Object.values(state.cfg.channels));
  const subscriptions = [];
  for (const c of msg.channels) {
    if (!wanted.has(c.topic) || c.encoding !== "cdr" || c.schemaEncoding !== "ros2msg") continue;
    const id = Object.keys(state.subs).length + 1;
    state.subs[id] = { topic: c.topic, decode: AhisCdr.makeDecoder(c.schemaName, c.schema) };
    subscriptions.push({ id, channelId: c.id });
  }
  if (subscriptions.length) ws.send(JSON.stringify({ op: "subscribe", subscriptions }));
}

// ------------------------------------------------------------------ drawing
const canvas = document.getElementById("scope");
const ctx2d = canvas.getContext("2d");

function niceStep(span, target) {
  const raw = span / target, mag = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * mag >= raw) return m * mag;
  return 10 * mag;
}
// stamps after 1973 are wall-clock time (realtime plant, real rig): show the clock time;
// lockstep stamps are emulated seconds from the start of the run
const isWallClock = (t) => t > 1e8;
function timeLabel(t, step) {
  if (!isWallClock(t)) return `${fmt(t, step)} s`;
  const d = new Date(t * 1000), two = (n) => String(n).padStart(2, "0");
  const frac = step < 1 ? "." + String(Math.round((t % 1) * 10) % 10) : "";
  return `${two(d.getHours())}:${two(d.getMinutes())}:${two(d.getSeconds())}${frac}`;
}
const fmt = (v, step) => v.toFixed(Math.max(0, -Math.floor(Math.log10(step) + 1e-9)));

function draw(g, W, H) {
  g.fillStyle = "#111418"; g.fillRect(0, 0, W, H);
  if (!state.cfg) return;
  const list = panels();
  const left = 64, right = 210, top = 4, bottom = 24, gap = 8;
  const ph = (H - top - bottom - gap * (list.length - 1)) / list.length;
  const t1 = state.endT, t0 = t1 - state.windowS;
  const x = (t) => left + (t - t0) / state.windowS * (W - left - right);
  let drawn = 0;
  let first = NaN;
  for (const i of tr.roll.between(t0, t1)) { first = tr.roll.t[i]; break; }
  state.spanS = Number.isFinite(first) ? t1 - first : 0;
  list.forEach((p, k) => {
    const y0 = top + k * (ph + gap);
    g.fillStyle = "#171b21"; g.fillRect(left, y0, W - left - right, ph);
    // y range: the data in the window (and, for the command, the limit lines)
    let lo = Infinity, hi = -Infinity;
    for (const trc of p.traces) for (const i of trc.between(t0, t1)) { lo = Math.min(lo, trc.v[i]); hi = Math.max(hi, trc.v[i]); }
    if (p.showLines) { lo = Math.min(lo, -p.limit); hi = Math.max(hi, p.limit); }
    if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const y = (v) => y0 + ph - (v - lo) / (hi - lo) * ph;
    // grid and axis labels
    g.font = "11px DejaVu Sans Mono, monospace"; g.textAlign = "right"; g.textBaseline = "middle";
    const ys = niceStep(hi - lo, 4);
    for (let v = Math.ceil(lo / ys) * ys; v <= hi; v += ys) {
      g.strokeStyle = Math.abs(v) < ys * 1e-6 ? "#3a424d" : "#242a32"; g.lineWidth = 1;
      g.beginPath(); g.moveTo(left, y(v)); g.lineTo(W - right, y(v)); g.stroke();
      g.fillStyle = "#8a939f"; g.fillText(fmt(v, ys), left - 6, y(v));
    }
    if (Number.isFinite(t1)) {
      const xs = niceStep(state.windowS, 8);
      for (let t = Math.ceil(t0 / xs) * xs; t <= t1; t += xs) {
        g.strokeStyle = "#242a32"; g.beginPath(); g.moveTo(x(t), y0); g.lineTo(x(t), y0 + ph); g.stroke();
        if (k === list.length - 1) { g.textAlign = "center"; g.textBaseline = "top"; g.fillText(timeLabel(t, xs), x(t), y0 + ph + 5); }
      }
    }
    // limit lines that fall inside the range
    g.save(); g.beginPath(); g.rect(left, y0, W - left - right, ph); g.clip();
    for (const [vals, color] of p.lines || []) {
      g.strokeStyle = color; g.setLineDash([6, 4]); g.lineWidth = 1;
      for (const v of vals) if (v > lo && v < hi) { g.beginPath(); g.moveTo(left, y(v)); g.lineTo(W - right, y(v)); g.stroke(); }
    }
    g.setLineDash([]);
    for (const trc of [...p.traces].reverse()) {   // first-listed trace on top (the law shows where clamped)
      g.strokeStyle = trc.color; g.lineWidth = 1.4; g.setLineDash(trc.dashed ? [3, 3] : []);
      g.beginPath(); let n = 0, prev = NaN;
      for (const i of trc.between(t0, t1)) {
        const px = x(trc.t[i]), py = y(trc.v[i]);
        // a gap in the samples (stream stalled, samples lost) shows as a gap, not as a straight line
        n && trc.t[i] - prev <= GAP_S ? g.lineTo(px, py) : g.moveTo(px, py);
        prev = trc.t[i]; n++;
      }
      g.stroke(); if (n >= 2) drawn++;
    }
    g.restore(); g.setLineDash([]);
    g.strokeStyle = "#2a3039"; g.strokeRect(left + 0.5, y0 + 0.5, W - left - right - 1, ph - 1);
    // legend with latest values, and how much of the limit the window used
    const lx = W - right + 10;
    g.textAlign = "left"; g.textBaseline = "top"; g.fillStyle = "#d5dae1"; g.font = "bold 12px DejaVu Sans, sans-serif";
    g.fillText(`${p.title} [${p.unit}]`, lx, y0 + 2);
    g.font = "11px DejaVu Sans Mono, monospace";
    let ly = y0 + 19;
    for (const trc of p.traces) {
      g.fillStyle = trc.color; g.fillRect(lx, ly + 4, 10, 3);
      g.fillStyle = "#b8c0ca"; g.fillText(trc.label, lx + 15, ly);
      g.textAlign = "right"; g.fillStyle = "#e6edf3";
      g.fillText(Number.isFinite(trc.last()) ? trc.last().toFixed(2) : "—", W - 6, ly);
      g.textAlign = "left"; ly += 14;
    }
    if (p.limit) {
      let peak = 0;
      for (const i of p.traces[0].between(t0, t1)) peak = Math.max(peak, Math.abs(p.traces[0].v[i]));
      const used = peak / p.limit;
      g.fillStyle = used >= state.cfg.trip_fraction ? COLORS.trip : used >= state.cfg.warn_fraction ? COLORS.clamp : "#8a939f";
      g.fillText(`peak ${pct(used)} of ±${p.limit.toFixed(0)}`, lx, ly); ly += 13;
      let lxx = lx;
      for (const [, color, label] of p.lines || []) {
        const w = g.measureText(label).width;
        if (lxx + w > W - 4) { lxx = lx; ly += 12; }
        g.fillStyle = color; g.fillText(label, lxx, ly); lxx += w + 8;
      }
    }
  });
  if (!Number.isFinite(t1)) {
    g.fillStyle = "#8a939f"; g.textAlign = "center"; g.font = "14px DejaVu Sans, sans-serif";
    g.fillText("waiting for samples from the rig…", W / 2, H / 2);
  }
  return drawn;
}

function frame() {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  if (canvas.width !== Math.round(r.width * dpr) || canvas.height !== Math.round(r.height * dpr)) {
    canvas.width = Math.round(r.width * dpr); canvas.height = Math.round(r.height * dpr);
  }
  if (!state.paused) {
    ctx2d.setTransform(dpr, 0, 0, dpr, 0, 0);
    state.tracesDrawn = draw(ctx2d, r.width, r.height) || 0;
    state.framesDrawn += 1;
  }
  updateText();
  requestAnimationFrame(frame);
}

// ------------------------------------------------------------------ text status
function updateText() {
  const s = state.safety, c = state.controller, p = state.progress;
  const saf = document.getElementById("safety"), ctl = document.getElementById("controller");
  if (s) {
    saf.textContent = s.tripped ? "TRIPPED" : s.level === 1 ? "safety WARNING" : "safety OK";
    saf.className = "pill " + (s.tripped ? "trip" : s.level === 1 ? "warn" : "ok");
    document.getElementById("trip").textContent = s.tripped ? `trip: ${s.trip_reason}` : "";
  }
  if (c) {
    ctl.textContent = `${c.mode}${c.preset ? "/" + c.preset : ""} · ${c.armed ? "ARMED" : "disarmed"}${c.saturated ? " · saturated" : ""}`;
    ctl.className = "pill " + (c.armed ? "warn" : "off");
  }
  const sw = document.getElementById("sweep");
  if (p && p.state && p.state !== "idle") {
    const eta = p.eta_s > 0 ? ` · ETA ${p.eta_s.toFixed(0)} s` : "";
    sw.textContent = `sweep ${p.run_name} · ${p.state} · step ${p.step_index + 1}/${p.step_count} · ` +
      `${p.frequency_hz.toFixed(2)} Hz · ${p.percent.toFixed(1)} %${eta}` + (p.message ? ` · ${p.message}` : "");
  } else {
    sw.textContent = "sweep — none running";
  }
  const count = document.getElementById("sample-count");
  count.textContent = String(state.samples); count.dataset.count = String(state.samples);
}

setInterval(() => {                 // received rates per channel, once a second (wall clock)
  state.rates = { ...state.rateCount }; state.rateCount = {};
  const ch = state.cfg ? state.cfg.channels : {};
  const r = (k) => state.rates[ch[k]] || 0;
  document.getElementById("rates").textContent = `lvdt ${r("lvdt")}/s · pressure ${r("pressure")}/s · command ${r("motor_command")}/s`;
}, 1000);

// ------------------------------------------------------------------ controls
document.getElementById("pause").onclick = (ev) => {
  state.paused = !state.paused;
  ev.target.textContent = state.paused ? "Resume" : "Pause";
  ev.target.classList.toggle("active", state.paused);
};
document.getElementById("window").onchange = (ev) => {
  state.windowS = parseFloat(ev.target.value);
  if (state.paused) { ctx2d.setTransform(window.devicePixelRatio || 1, 0, 0, window.devicePixelRatio || 1, 0, 0);
    const r = canvas.getBoundingClientRect(); draw(ctx2d, r.width, r.height); }
};
// the visible window as a PNG, with a caption: what, when, and the safety / sweep state then
function snapshotPng() {
  const dpr = window.devicePixelRatio || 1, cap = 44, out = document.createElement("canvas");
  out.width = canvas.width; out.height = canvas.height + Math.round(cap * dpr);
  const g = out.getContext("2d");
  g.fillStyle = "#111418"; g.fillRect(0, 0, out.width, out.height);
  g.scale(dpr, dpr); g.textBaseline = "top";
  g.fillStyle = "#d5dae1"; g.font = "bold 13px DejaVu Sans, sans-serif";
  const end = Number.isFinite(state.endT) ? timeLabel(state.endT, 0.1) : "—";
  g.fillText(`AHIS rig live scope — ${state.windowS} s window ending ${end} — saved ${new Date().toISOString()}`, 10, 6);
  g.font = "12px DejaVu Sans Mono, monospace"; g.fillStyle = "#8a939f";
  g.fillText(`${document.getElementById("safety").textContent} · ${document.getElementById("controller").textContent} · ` +
             document.getElementById("sweep").textContent, 10, 24);
  g.setTransform(1, 0, 0, 1, 0, 0); g.drawImage(canvas, 0, Math.round(cap * dpr));
  return out.toDataURL("image/png");
}
state.snapshotPng = snapshotPng;
document.getElementById("png").onclick = () => {
  const a = document.createElement("a");
  a.download = `ahis-scope-${new Date().toISOString().replace(/[:.]/g, "-")}.png`; a.href = snapshotPng(); a.click();
};

fetch("config.json").then((r) => r.json()).then((cfg) => { state.cfg = cfg; connect(); requestAnimationFrame(frame); });
