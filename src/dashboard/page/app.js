// fuzzy-lqr-sitl dashboard: plain JavaScript, no dependencies.
// Live mode streams /api/v/ID/stream (server-sent events, schema
// fuzzy-lqr-sitl/dashboard-v1); report mode (report.html of `experiment`)
// draws the same plots from recorded traces in window.FLQR_REPORT.
"use strict";

const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const SET_COLORS = ["#d62728", "#ff7f0e", "#2ca02c", "#1f77b4", "#9467bd"];

// ---------------------------------------------------------------- drawing

// Sizes a canvas to its CSS width and data-h height on this screen.
function fit(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(200, canvas.clientWidth || canvas.parentElement.clientWidth);
  const h = Number(canvas.dataset.h || 220);
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
    canvas.style.height = h + "px";
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  ctx.font = "11px system-ui, sans-serif";
  return { ctx, w, h };
}

// Round tick values covering [lo, hi].
function ticks(lo, hi, n) {
  const span = hi - lo;
  if (!(span > 0)) return [lo];
  const raw = span / Math.max(1, n);
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

function fmt(v, digits) {
  if (v === null || v === undefined || !isFinite(v)) return "–";
  const a = Math.abs(v);
  if (digits !== undefined) return v.toFixed(digits);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
  return v.toPrecision(4).replace(/\.?0+$/, "");
}

// Limits of the finite values of `series` between t0 and t1, padded.
function yRange(series, t0, t1, extra) {
  let lo = Infinity, hi = -Infinity;
  for (const s of series) {
    for (let i = 0; i < s.t.length; i++) {
      const v = s.v[i];
      if (s.t[i] >= t0 && s.t[i] <= t1 && v !== null && isFinite(v)) {
        if (v < lo) lo = v;
        if (v > hi) hi = v;
      }
    }
  }
  for (const v of extra || []) {
    if (isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  }
  if (!isFinite(lo)) return [0, 1];
  if (hi - lo < 1e-9) { const m = Math.max(Math.abs(lo) * 0.05, 1e-6); return [lo - m, hi + m]; }
  const pad = (hi - lo) * 0.08;
  return [lo - pad, hi + pad];
}

// Stacked time plots sharing the x axis (simulated time [s]).
// rows: [{label, series: [{name, color, dash, t, v}], hlines: [{v, color}], ylim}]
function timePlot(canvas, t0, t1, rows) {
  const { ctx, w, h } = fit(canvas);
  const L = 58, R = 8, T = 4, B = 20;
  const rh = (h - T - B) / rows.length;
  const X = (t) => L + ((t - t0) / (t1 - t0 || 1)) * (w - L - R);
  rows.forEach((row, k) => {
    const top = T + k * rh, bot = top + rh - 6;
    const [lo, hi] = row.ylim || yRange(row.series, t0, t1, (row.hlines || []).map((l) => l.v));
    const Y = (v) => bot - ((v - lo) / (hi - lo)) * (bot - top - 12);
    ctx.strokeStyle = "#dde1e7";
    ctx.fillStyle = "#667";
    ctx.lineWidth = 1;
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (const v of ticks(lo, hi, Math.max(2, Math.floor(rh / 35)))) {
      const y = Y(v);
      if (y < top + 10 || y > bot) continue;
      ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(w - R, y); ctx.stroke();
      ctx.fillText(fmt(v), L - 4, y);
    }
    ctx.strokeRect(L, top + 10, w - L - R, bot - top - 10);
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.fillStyle = "#1d2330";
    ctx.fillText(row.label, L + 4, top);
    let lx = L + 8 + ctx.measureText(row.label).width + 10;
    for (const l of row.hlines || []) {
      ctx.strokeStyle = l.color || "#999";
      ctx.setLineDash([5, 4]);
      ctx.beginPath(); ctx.moveTo(L, Y(l.v)); ctx.lineTo(w - R, Y(l.v)); ctx.stroke();
      ctx.setLineDash([]);
    }
    ctx.save();
    ctx.beginPath(); ctx.rect(L, top + 10, w - L - R, bot - top - 10); ctx.clip();
    for (const s of row.series) {
      ctx.strokeStyle = s.color;
      ctx.lineWidth = s.width || 1.5;
      ctx.setLineDash(s.dash ? [6, 4] : []);
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < s.t.length; i++) {
        const v = s.v[i];
        if (s.t[i] < t0 - 1 || v === null || !isFinite(v)) { pen = false; continue; }
        const x = X(s.t[i]), y = Y(v);
        if (pen) ctx.lineTo(x, y); else ctx.moveTo(x, y);
        pen = true;
      }
      ctx.stroke();
    }
    ctx.restore();
    ctx.setLineDash([]);
    for (const s of row.series) {
      if (!s.name) continue;
      ctx.fillStyle = s.color;
      ctx.fillText(s.name, lx, top);
      lx += ctx.measureText(s.name).width + 10;
    }
  });
  ctx.fillStyle = "#667";
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (const t of ticks(t0, t1, Math.floor((w - L) / 70))) if (X(t) < w - R - 30) ctx.fillText(fmt(t), X(t), h - B + 4);
  ctx.textAlign = "right";
  ctx.fillText("t [s]", w - R, h - B + 4);
}

// Triangles of one group of sets (Eq. 4/5): theta[off + 3i ..] = b-, b+, c.
// An input set's membership at z (fuzzy.mf_shape; each keeps the
// triangle's half-widths at half membership).
function membership(shape, z, lo, hi, c) {
  const d = z - c, w = d <= 0 ? lo : hi;
  if (shape === "gaussian") { const s = 0.42466090014400953 * w; return Math.exp(-0.5 * (d / s) ** 2); }
  if (shape === "bell") return 1 / (1 + (d / (0.5 * w)) ** 4);
  return Math.max(0, 1 - Math.abs(d) / w);
}

function drawSets(ctx, theta, off, n, names, X, Y, dash, shape, range) {
  for (let i = 0; i < n; i++) {
    const lo = theta[off + 3 * i], hi = theta[off + 3 * i + 1], c = theta[off + 3 * i + 2];
    ctx.strokeStyle = SET_COLORS[i % SET_COLORS.length];
    ctx.lineWidth = dash ? 1 : 2;
    ctx.setLineDash(dash ? [5, 4] : []);
    ctx.beginPath();
    if (shape && shape !== "triangle") {
      for (let k = 0; k <= 120; k++) {
        const z = range[0] + ((range[1] - range[0]) * k) / 120;
        const m = membership(shape, z, lo, hi, c);
        if (k === 0) ctx.moveTo(X(z), Y(m)); else ctx.lineTo(X(z), Y(m));
      }
    } else {
      ctx.moveTo(X(c - lo), Y(0)); ctx.lineTo(X(c), Y(1)); ctx.lineTo(X(c + hi), Y(0));
    }
    ctx.stroke();
    if (!dash) {
      ctx.fillStyle = SET_COLORS[i % SET_COLORS.length];
      ctx.textAlign = "center";
      ctx.fillText(names[i], X(c), Y(1) - 2);
    }
  }
  ctx.setLineDash([]);
}

// The 5 + 5 input and 4 output membership functions, initial dashed.
function mfPlot(canvas, theta, initial, hello) {
  const { ctx, w, h } = fit(canvas);
  const groups = [
    { label: "e [m]", off: 0, n: 5, range: hello.e_range, names: hello.input_sets },
    { label: "ė [m/s]", off: 15, n: 5, range: hello.e_dot_range, names: hello.input_sets },
    { label: "output y [–]", off: 30, n: 4, range: [-1, 1], names: hello.output_sets },
  ];
  const L = 30, R = 8, gh = h / groups.length;
  groups.forEach((g, k) => {
    const top = k * gh + 14, bot = (k + 1) * gh - 16;
    const X = (v) => L + ((v - g.range[0]) / (g.range[1] - g.range[0])) * (w - L - R);
    const Y = (m) => bot - m * (bot - top);
    ctx.save();
    ctx.beginPath(); ctx.rect(L, top - 14, w - L - R, bot - top + 16); ctx.clip();
    // the output sets stay triangles (Eq. 10)
    const shape = g.off < 30 ? hello.mf_shape : "triangle";
    drawSets(ctx, initial, g.off, g.n, g.names, X, Y, true, shape, g.range);
    drawSets(ctx, theta, g.off, g.n, g.names, X, Y, false, shape, g.range);
    ctx.restore();
    ctx.strokeStyle = "#999";
    ctx.beginPath(); ctx.moveTo(L, bot); ctx.lineTo(w - R, bot); ctx.stroke();
    ctx.fillStyle = "#667";
    ctx.textBaseline = "top";
    ctx.textAlign = "center";
    for (const v of ticks(g.range[0], g.range[1], 8)) ctx.fillText(fmt(v), X(v), bot + 2);
    ctx.textAlign = "left";
    ctx.fillStyle = "#1d2330";
    ctx.fillText(g.label, 2, top - 14);
    ctx.textBaseline = "alphabetic";
    ctx.fillStyle = "#667";
    ctx.textAlign = "right";
    ctx.fillText("1", L - 4, top + 4);
    ctx.fillText("0", L - 4, bot);
  });
}

// Perceptually ordered colour for T in [0, 1] (dark blue to yellow).
function heat(v) {
  const s = [[48, 18, 59], [40, 120, 200], [33, 190, 160], [170, 220, 60], [250, 230, 40]];
  const x = Math.min(1, Math.max(0, v)) * (s.length - 1);
  const i = Math.min(s.length - 2, Math.floor(x)), f = x - i;
  const c = s[i].map((a, j) => Math.round(a + (s[i + 1][j] - a) * f));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

// The fuzzy surface T(e, ė) and the operating point.
function surfacePlot(canvas, surf, point) {
  const { ctx, w, h } = fit(canvas);
  if (!surf) return;
  const L = 46, R = 54, T = 6, B = 30;
  const n = surf.e.length, m = surf.e_dot.length;
  const cw = (w - L - R) / n, ch = (h - T - B) / m;
  for (let j = 0; j < m; j++) {
    for (let i = 0; i < n; i++) {
      ctx.fillStyle = heat(surf.T[j][i]);
      ctx.fillRect(L + i * cw, h - B - (j + 1) * ch, cw + 0.6, ch + 0.6);
    }
  }
  const e0 = surf.e[0], e1 = surf.e[n - 1], d0 = surf.e_dot[0], d1 = surf.e_dot[m - 1];
  const X = (e) => L + cw / 2 + ((e - e0) / (e1 - e0)) * (w - L - R - cw);
  const Y = (d) => h - B - ch / 2 - ((d - d0) / (d1 - d0)) * (h - T - B - ch);
  ctx.fillStyle = "#667";
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (const v of ticks(e0, e1, 8)) ctx.fillText(fmt(v), X(v), h - B + 2);
  ctx.fillText("e [m]", (L + w - R) / 2, h - 13);
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (const v of ticks(d0, d1, 6)) ctx.fillText(fmt(v), L - 4, Y(v));
  ctx.save();
  ctx.translate(10, (T + h - B) / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textAlign = "center";
  ctx.fillText("ė [m/s]", 0, 0);
  ctx.restore();
  for (let k = 0; k <= 20; k++) {
    ctx.fillStyle = heat(k / 20);
    ctx.fillRect(w - R + 12, h - B - (k + 1) * ((h - T - B) / 21), 12, (h - T - B) / 21 + 0.6);
  }
  ctx.fillStyle = "#667";
  ctx.textAlign = "left";
  ctx.fillText("T 1", w - R + 26, T + 6);
  ctx.fillText("0", w - R + 26, h - B - 6);
  if (point) {
    const e = Math.min(e1, Math.max(e0, point[0])), d = Math.min(d1, Math.max(d0, point[1]));
    ctx.strokeStyle = "#fff";
    ctx.lineWidth = 3;
    ctx.beginPath(); ctx.arc(X(e), Y(d), 6, 0, 2 * Math.PI); ctx.stroke();
    ctx.strokeStyle = "#d62728";
    ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.arc(X(e), Y(d), 6, 0, 2 * Math.PI); ctx.stroke();
  }
}

// Local map, north up: world x is north and y west, so east = -y.
function mapPlot(canvas, map, track, pos, yaw) {
  const { ctx, w, h } = fit(canvas);
  const pts = track.slice();
  if (map) {
    pts.push(map.home);
    for (const it of map.mission) if (it.xy) pts.push(it.xy);
    for (const z of map.fence.zones) {
      if (z.polygon) pts.push(...z.polygon);
      if (z.center) { pts.push([z.center[0] + z.radius, z.center[1] + z.radius], [z.center[0] - z.radius, z.center[1] - z.radius]); }
    }
    if (map.fence.max_hor_m > 0) pts.push([map.home[0] + map.fence.max_hor_m, map.home[1] + map.fence.max_hor_m], [map.home[0] - map.fence.max_hor_m, map.home[1] - map.fence.max_hor_m]);
  }
  if (pos) pts.push(pos);
  let n0 = Infinity, n1 = -Infinity, e0 = Infinity, e1 = -Infinity;
  for (const p of pts) {
    if (!p || !isFinite(p[0]) || !isFinite(p[1])) continue;
    n0 = Math.min(n0, p[0]); n1 = Math.max(n1, p[0]);
    e0 = Math.min(e0, -p[1]); e1 = Math.max(e1, -p[1]);
  }
  if (!isFinite(n0)) { n0 = -5; n1 = 5; e0 = -5; e1 = 5; }
  const span = Math.max(10, (n1 - n0) * 1.2, (e1 - e0) * 1.2);
  const cn = (n0 + n1) / 2, ce = (e0 + e1) / 2;
  const scale = Math.min(w, h - 16) / span;
  const P = (p) => [w / 2 + (-p[1] - ce) * scale, (h - 16) / 2 - (p[0] - cn) * scale];
  ctx.strokeStyle = "#eef0f3";
  for (const v of ticks(ce - w / 2 / scale, ce + w / 2 / scale, 8)) {
    const x = w / 2 + (v - ce) * scale;
    ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, h - 16); ctx.stroke();
  }
  for (const v of ticks(cn - h / 2 / scale, cn + h / 2 / scale, 6)) {
    const y = (h - 16) / 2 - (v - cn) * scale;
    ctx.beginPath(); ctx.moveTo(0, y); ctx.lineTo(w, y); ctx.stroke();
  }
  if (map) {
    ctx.lineWidth = 1.5;
    if (map.fence.max_hor_m > 0) {
      const c = P(map.home);
      ctx.strokeStyle = "#b3261e"; ctx.setLineDash([6, 4]);
      ctx.beginPath(); ctx.arc(c[0], c[1], map.fence.max_hor_m * scale, 0, 2 * Math.PI); ctx.stroke();
      ctx.setLineDash([]);
    }
    for (const z of map.fence.zones) {
      ctx.strokeStyle = z.kind === "inclusion" ? "#2ca02c" : "#b3261e";
      ctx.beginPath();
      if (z.polygon) { z.polygon.forEach((p, i) => { const q = P(p); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); }); ctx.closePath(); }
      else { const c = P(z.center); ctx.arc(c[0], c[1], z.radius * scale, 0, 2 * Math.PI); }
      ctx.stroke();
    }
    ctx.strokeStyle = "#9467bd";
    ctx.fillStyle = "#9467bd";
    ctx.beginPath();
    let first = true;
    for (const it of map.mission) {
      if (!it.xy) continue;
      const q = P(it.xy);
      if (first) ctx.moveTo(q[0], q[1]); else ctx.lineTo(q[0], q[1]);
      first = false;
    }
    ctx.stroke();
    for (const it of map.mission) {
      if (!it.xy) continue;
      const q = P(it.xy);
      ctx.beginPath(); ctx.arc(q[0], q[1], 3.5, 0, 2 * Math.PI); ctx.fill();
      ctx.fillText(String(it.seq), q[0] + 5, q[1] - 5);
    }
    const hm = P(map.home);
    ctx.fillStyle = "#1d2330";
    ctx.font = "15px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    ctx.fillText("⌂", hm[0], hm[1]);
    ctx.font = "11px system-ui, sans-serif";
  }
  ctx.strokeStyle = "#1f77b4";
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  track.forEach((p, i) => { const q = P(p); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
  ctx.stroke();
  if (pos) {
    const q = P(pos);
    // heading: yaw about up from north toward west (the world frame)
    const a = isFinite(yaw) ? yaw : 0;
    const dx = -Math.sin(a), dy = -Math.cos(a);
    ctx.fillStyle = "#d62728";
    ctx.beginPath();
    ctx.moveTo(q[0] + dx * 10, q[1] + dy * 10);
    ctx.lineTo(q[0] - dy * 5 - dx * 4, q[1] + dx * 5 - dy * 4);
    ctx.lineTo(q[0] + dy * 5 - dx * 4, q[1] - dx * 5 - dy * 4);
    ctx.closePath();
    ctx.fill();
  }
  ctx.fillStyle = "#667";
  ctx.textAlign = "left";
  ctx.textBaseline = "bottom";
  ctx.fillText(`grid ${fmt(ticks(0, span, 8)[1] || 1)} m · N ↑ · E →`, 4, h - 2);
}

// --------------------------------------------------------------- history

// Columnar samples over simulated time, trimmed to `keep` seconds.
class History {
  constructor(keep) { this.keep = keep; this.t = []; this.cols = {}; }
  push(t, row) {
    if (this.t.length && t < this.t[this.t.length - 1]) this.clear();
    this.t.push(t);
    for (const k in row) (this.cols[k] || (this.cols[k] = new Array(this.t.length - 1).fill(null))).push(row[k]);
    for (const k in this.cols) if (this.cols[k].length < this.t.length) this.cols[k].push(null);
    let drop = 0;
    while (drop < this.t.length && this.t[drop] < t - this.keep) drop++;
    if (drop > 256) {
      this.t.splice(0, drop);
      for (const k in this.cols) this.cols[k].splice(0, drop);
    }
  }
  clear() { this.t = []; this.cols = {}; }
  s(key, name, color, dash) { return { name, color, dash, t: this.t, v: this.cols[key] || [] }; }
}

function $(id) { return document.getElementById(id); }

// ------------------------------------------------------------------ live

const live = {
  id: null, hello: null, latest: null, surface: null, map: null,
  hist: new History(600), track: [], states: 0, dirty: false, draws: 0,
};
window.flqr = live;

function sampleRow(s) {
  const r = {
    z: s.pos[2], z_true: s.z_true, r: s.setpoint_z, zm: s.z_m, T: s.T,
    eps: s.eps, cost: s.cost, eff_hat: s.eff_hat, nis: s.ekf_nis, ptr: s.ekf_p_trace_ratio,
  };
  s.k.forEach((v, i) => (r["k" + (i + 1)] = v));
  (s.x || []).forEach((v, i) => (r["x" + (i + 1)] = v));
  r.hover = s.hover_thrust;
  s.pwm.forEach((v, i) => (r["pwm" + (i + 1)] = v));
  s.eff_true.forEach((v, i) => (r["eff" + (i + 1)] = v));
  return r;
}

function drawLive() {
  live.dirty = false;
  const s = live.latest, hello = live.hello;
  if (!s || !hello) return;
  live.draws++;
  const W = Number($("window").value);
  const t1 = Math.max(s.t, W * 0.02), t0 = t1 - W;
  const H = live.hist;
  timePlot($("p-alt"), t0, t1, [{
    label: "altitude [m]",
    series: [H.s("r", "setpoint r", "#888", true), H.s("zm", "reference z_m", COLORS[2]), H.s("z_true", "truth", COLORS[3]), H.s("z", "estimate z", COLORS[0])],
  }]);
  // a baseline has no schedule: its own internal state takes the panel
  const inner = {
    px4: [["hover thrust (HTE) [0-1]", "hover"], ["velocity error [m/s]", "x2"], ["velocity integrator [m/s²]", "x4"]],
    ardupilot: [["hover throttle (learnt) [0-1]", "hover"], ["velocity error [m/s]", "x2"], ["accel. integrator [‰]", "x4"]],
    indi: [["height error [m]", "x1"], ["velocity error [m/s]", "x2"], ["filtered accel. error [m/s²]", "x3"]],
    l1: [["height error [m]", "x1"], ["disturbance estimate σ̂ [m/s²]", "x3"], ["compensation u_ad [m/s²]", "x4"]],
  }[s.controller];
  timePlot($("p-gain"), t0, t1, inner
    ? inner.map(([label, key], i) => ({ label, series: [H.s(key, "", COLORS[i])] }))
    : [
      { label: "T [–]", series: [H.s("T", "", COLORS[4])], ylim: [-0.05, 1.05] },
      { label: "K1 [N/m]", series: [H.s("k1", "", COLORS[0])] },
      { label: "K2 [N s/m]", series: [H.s("k2", "", COLORS[1])] },
      { label: "K3 [–]", series: [H.s("k3", "", COLORS[2])] },
      { label: "K4 [N/(m s)]", series: [H.s("k4", "", COLORS[3])] },
    ]);
  mfPlot($("p-mf"), s.theta, hello.initial_theta, hello);
  surfacePlot($("p-surface"), live.surface, [s.e, s.e_dot]);
  const lim = s.pwm_limits;
  timePlot($("p-pwm"), t0, t1, [{
    label: "PWM [0-1]",
    series: [1, 2, 3, 4].map((i) => H.s("pwm" + i, "motor " + i, COLORS[i - 1])),
    hlines: [{ v: lim[0], color: "#b3261e" }, { v: lim[1], color: "#b3261e" }],
  }]);
  timePlot($("p-eff"), t0, t1, [{
    label: "effectiveness [0-1]",
    series: [1, 2, 3, 4].map((i) => H.s("eff" + i, "motor " + i, COLORS[i - 1])).concat([H.s("eff_hat", "estimate", "#1d2330", true)]),
  }]);
  timePlot($("p-ekf"), t0, t1, [
    { label: "ε [m]", series: [H.s("eps", "", COLORS[1])] },
    { label: "cost [m²]", series: [H.s("cost", "", COLORS[4])] },
    { label: "NIS [–]", series: [H.s("nis", "", COLORS[2])] },
    { label: "tr P / tr P₀ [–]", series: [H.s("ptr", "", COLORS[3])] },
  ]);
  mapPlot($("p-map"), live.map, live.track, [s.pos[0], s.pos[1]], s.yaw);
}

function schedule() {
  if (!live.dirty) { live.dirty = true; requestAnimationFrame(drawLive); }
}

function showState(s) {
  const pill = (el, text, cls) => { el.textContent = text; el.className = "pill " + (cls || ""); };
  pill($("armed"), s.armed ? "ARMED" : "disarmed", s.armed ? "warn" : "");
  pill($("mode"), s.mode, "");
  const names = { lqr: "LQR", px4: "PX4 cascade", ardupilot: "ArduCopter", indi: "INDI", l1: "L1 adaptive" };
  pill($("ctrl"), s.controller === "fuzzy_lqr" ? "fuzzy-LQR" + (s.learning ? " · learning" : "") : (names[s.controller] || s.controller), "");
  $("clock").textContent = "t = " + fmt(s.t, 1) + " s";
  $("alt-value").textContent = fmt(s.pos[2], 2) + " m";
  $("t-value").textContent = "T = " + fmt(s.T, 3);
  $("eps-value").textContent = "ε = " + fmt(s.eps) + " m";
  $("ekf-updates").textContent = s.ekf_updates + " updates · mean NIS " + fmt(s.ekf_nis_mean, 2) + " · " + s.ekf_guard_resets + " guard resets";
  $("kv-mode").textContent = s.mode + (s.crashed ? " (crashed: " + s.crashed + ")" : "");
  $("kv-armed").textContent = s.armed ? "armed" : "disarmed";
  $("kv-landed").textContent = s.landed.replace("_", " ");
  const b = s.battery;
  $("kv-battery").textContent = `${fmt(b.voltage_v, 2)} V · ${fmt(b.current_a, 1)} A · ${fmt(b.remaining * 100, 0)} %`;
  $("kv-ctrl").textContent = { fuzzy_lqr: "fuzzy-LQR", lqr: "LQR", px4: "PX4 cascade", ardupilot: "ArduCopter", indi: "INDI", l1: "L1 adaptive" }[s.controller] || s.controller;
  $("kv-learning").textContent = s.learning ? "on" : "off";
  $("kv-pos").textContent = `${fmt(s.pos[0], 2)}, ${fmt(-s.pos[1], 2)}, ${fmt(s.pos[2], 2)}`;
  $("c-learning").textContent = "Learning: " + (s.learning ? "on → off" : "off → on");
  $("c-mode").textContent = "Switch to " + (s.controller === "fuzzy_lqr" ? "LQR" : "fuzzy-LQR");
  if (document.activeElement !== $("c-select")) $("c-select").value = s.controller;
}

function addStatus(m) {
  const li = document.createElement("li");
  li.className = m.severity;
  li.textContent = `[${fmt(m.t, 2)} s] ${m.text}`;
  const feed = $("status-feed");
  feed.appendChild(li);
  while (feed.children.length > 200) feed.removeChild(feed.firstChild);
  feed.scrollTop = feed.scrollHeight;
}

async function control(body) {
  const out = $("c-result");
  try {
    const r = await fetch(`api/v/${live.id}/command`, {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
    });
    const j = await r.json();
    out.textContent = j.ok ? j.text : "refused: " + j.error;
    out.className = j.ok ? "" : "bad";
  } catch (e) {
    out.textContent = "no answer: " + e;
    out.className = "bad";
  }
}

function openVehicle(id, count) {
  live.id = id;
  $("dash").hidden = false;
  $("vehicle-name").textContent = "vehicle " + id;
  if (count > 1) $("fleet").innerHTML = `<a href="./" style="color:#fff">all ${count} vehicles</a>`;
  $("c-download").href = `api/v/${id}/mf_learned.json`;
  $("c-fault").onclick = () => control({ action: "fault", motor: Number($("c-motor").value), fraction: Number($("c-fraction").value) });
  $("c-clear").onclick = () => control({ action: "clear_fault", motor: Number($("c-motor").value) });
  $("c-learning").onclick = () => control({ action: "learning", on: !(live.latest && live.latest.learning) });
  $("c-reset").onclick = () => control({ action: "reset_mf" });
  $("c-mode").onclick = () => control({ action: "controller", mode: live.latest && live.latest.controller === "fuzzy_lqr" ? "lqr" : "fuzzy_lqr" });
  $("c-select").onchange = () => control({ action: "controller", mode: $("c-select").value });
  $("window").onchange = schedule;
  window.addEventListener("resize", schedule);
  const es = new EventSource(`api/v/${id}/stream`);
  const conn = $("conn");
  es.onopen = () => { conn.textContent = "live"; conn.className = "pill ok"; };
  es.onerror = () => {
    const closed = es.readyState === EventSource.CLOSED;
    conn.textContent = closed ? "closed (too many pages open?)" : "reconnecting";
    conn.className = "pill bad";
  };
  es.addEventListener("hello", (e) => { live.hello = JSON.parse(e.data); live.hist.clear(); live.track = []; });
  es.addEventListener("state", (e) => {
    const s = JSON.parse(e.data);
    live.latest = s;
    live.states++;
    live.hist.push(s.t, sampleRow(s));
    const last = live.track[live.track.length - 1];
    if (!last || Math.hypot(last[0] - s.pos[0], last[1] - s.pos[1]) > 0.05) live.track.push([s.pos[0], s.pos[1]]);
    if (live.track.length > 5000) live.track.splice(0, 1000);
    showState(s);
    schedule();
  });
  es.addEventListener("surface", (e) => { live.surface = JSON.parse(e.data); schedule(); });
  es.addEventListener("map", (e) => { live.map = JSON.parse(e.data); schedule(); });
  es.addEventListener("status", (e) => addStatus(JSON.parse(e.data)));
}

async function showList() {
  $("list").hidden = false;
  $("conn").textContent = "fleet";
  const refresh = async () => {
    try {
      const j = await (await fetch("api/vehicles")).json();
      const rows = j.vehicles.map((v) => `<tr><td><a href="?v=${v.system_id}">vehicle ${v.system_id}</a></td><td>${v.mode}</td><td>${v.armed ? "armed" : "disarmed"}</td><td>${fmt(v.altitude_m, 2)}</td><td>${fmt(v.t, 1)}</td></tr>`);
      document.querySelector("#vehicles tbody").innerHTML = rows.join("");
    } catch (e) { /* the service went away: keep the last list */ }
  };
  await refresh();
  setInterval(refresh, 1000);
}

async function startLive() {
  const want = new URLSearchParams(location.search).get("v");
  let list;
  try {
    list = (await (await fetch("api/vehicles")).json()).vehicles;
  } catch (e) {
    $("conn").textContent = "no service";
    $("conn").className = "pill bad";
    return;
  }
  if (want !== null) openVehicle(Number(want), list.length);
  else if (list.length === 1) openVehicle(list[0].system_id, 1);
  else showList();
}

// ---------------------------------------------------------------- report

// report.html: the recorded runs of one experiment scenario.
function startReport(R) {
  $("conn").textContent = "report · " + R.scenario;
  $("vehicle-name").textContent = "experiment";
  const byName = {};
  R.runs.forEach((r, i) => { r.color = COLORS[i % COLORS.length]; byName[r.name] = r; });
  const sel = $("r-ctrl"), from = $("r-from"), to = $("r-to");
  const end = Math.max(...R.runs.map((r) => r.t[r.t.length - 1]));
  from.max = to.max = end; to.value = end; from.value = 0;
  R.runs.forEach((r) => {
    const o = document.createElement("option"); o.value = o.textContent = r.name; sel.appendChild(o);
    const l = document.createElement("label");
    l.innerHTML = `<input type="checkbox" value="${r.name}" checked> <span style="color:${r.color}">${r.name}</span>`;
    $("r-shown").appendChild(l);
  });
  if (byName.fuzzy_lqr) sel.value = "fuzzy_lqr";
  const S = (r, key, name, color, dash, i) => ({ name, color, dash, t: r.t, v: i === undefined ? r[key] : r[key].map((x) => x[i]) });
  const draw = () => {
    const t0 = Math.min(Number(from.value), Number(to.value) - 0.1), t1 = Math.max(Number(to.value), t0 + 0.1);
    const shown = [...document.querySelectorAll("#r-shown input:checked")].map((c) => byName[c.value]);
    const one = byName[sel.value];
    timePlot($("p-alt"), t0, t1, [{
      label: "altitude [m]",
      series: (shown[0] ? [S(shown[0], "setpoint", "setpoint r", "#888", true)] : []).concat(shown.map((r) => S(r, "z", r.name, r.color))),
    }]);
    timePlot($("p-gain"), t0, t1, [
      { label: "T [–] · " + one.name, series: [S(one, "T", "", COLORS[4])], ylim: [-0.05, 1.05] },
      { label: "K1 [N/m]", series: [S(one, "k", "", COLORS[0], false, 0)] },
      { label: "K2 [N s/m]", series: [S(one, "k", "", COLORS[1], false, 1)] },
      { label: "K3 [–]", series: [S(one, "k", "", COLORS[2], false, 2)] },
      { label: "K4 [N/(m s)]", series: [S(one, "k", "", COLORS[3], false, 3)] },
    ]);
    timePlot($("p-pwm"), t0, t1, [{
      label: "PWM [0-1] · " + one.name,
      series: [0, 1, 2, 3].map((i) => S(one, "pwm", "motor " + (i + 1), COLORS[i], false, i)),
      hlines: R.pwm_limits ? [{ v: R.pwm_limits[0], color: "#b3261e" }, { v: R.pwm_limits[1], color: "#b3261e" }] : [],
    }]);
    timePlot($("p-ekf"), t0, t1, [{ label: "ε [m] · " + one.name, series: [S(one, "eps", "", COLORS[1])] }]);
    if (R.fuzzy) {
      mfPlot($("p-mf"), R.fuzzy.final_theta, R.fuzzy.initial_theta, R.fuzzy);
      surfacePlot($("p-surface"), R.fuzzy.surface, null);
    }
    $("r-window").textContent = `${fmt(t0, 1)}-${fmt(t1, 1)} s`;
  };
  const keys = [...new Set(R.runs.flatMap((r) => Object.keys(r.metrics).filter((k) => typeof r.metrics[k] !== "object" || r.metrics[k] === null)))];
  $("r-metrics").innerHTML = "<tr><th>controller</th>" + keys.map((k) => `<th>${k}</th>`).join("") + "</tr>" +
    R.runs.map((r) => `<tr><th style="color:${r.color}">${r.name}</th>` + keys.map((k) => `<td>${typeof r.metrics[k] === "boolean" ? r.metrics[k] : fmt(r.metrics[k])}</td>`).join("") + "</tr>").join("");
  [sel, from, to].forEach((el) => (el.oninput = draw));
  $("r-shown").onchange = draw;
  window.addEventListener("resize", draw);
  draw();
}

if (window.FLQR_REPORT) startReport(window.FLQR_REPORT);
else startLive();
