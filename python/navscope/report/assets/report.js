/* navscope run report: plain JavaScript, no dependencies, no network. Reads the JSON block #navscope-data. */
(function () {
  "use strict";
  const T_START = performance.now();
  const D = JSON.parse(document.getElementById("navscope-data").textContent);

  // ------------------------------------------------------------------------------------------- utilities
  function unpack(p) {
    if (!p) return null;
    const bin = atob(p.b64);
    const u8 = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
    switch (p.dtype) {
      case "f32": return new Float32Array(u8.buffer);
      case "f64": return new Float64Array(u8.buffer);
      case "u16": return new Uint16Array(u8.buffer);
      case "i32": return new Int32Array(u8.buffer);
      case "i16": return new Int16Array(u8.buffer);
      case "u8": return u8;
      default: throw new Error("unknown packed dtype " + p.dtype);
    }
  }
  function $(id) { return document.getElementById(id); }
  function el(tag, attrs, children) {
    const e = document.createElement(tag);
    if (attrs) for (const k in attrs) {
      const v = attrs[k];
      if (v === null || v === undefined) continue;
      if (k === "text") e.textContent = v;
      else if (k === "html") e.innerHTML = v;
      else if (k === "class") e.className = v;
      else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v);
    }
    if (children) for (const c of children) if (c !== null && c !== undefined) e.append(c);
    return e;
  }
  // the one rule of navscope.base.numbers: fixed decimals per unit (m 3, cm 1, deg 2, s 1, severity 1, ...)
  const DECIMALS = D.decimals || { m: 3, cm: 1, deg: 2, s: 1, severity: 1, "%": 1, "": 3 };
  const SYMBOLS = D.unit_symbols || { deg: "°", severity: "", "": "" };
  function fixedU(v, unit, signed) {
    if (v === null || v === undefined || typeof v !== "number" || !isFinite(v)) return "–";
    const d = DECIMALS[unit] !== undefined ? DECIMALS[unit] : DECIMALS[""];
    let t = v.toFixed(d);
    if (+t === 0) t = (0).toFixed(d);
    return (signed && +t >= 0 ? "+" : "") + t;
  }
  function fmtU(v, unit, signed) {
    const t = fixedU(v, unit, signed);
    if (t === "–") return t;
    const sym = SYMBOLS[unit] !== undefined ? SYMBOLS[unit] : " " + unit;
    return t + sym;
  }
  // the unit a metric's path names (evaluation.json's field names carry them)
  function unitOfKey(key) {
    const parts = String(key).split(".");
    for (let i = parts.length - 1; i >= 0; i--) {
      const p = parts[i];
      if (p === "completeness" || p.endsWith("_pct") || p === "matched_fraction") return "%";
      if (p.endsWith("_deg_per_m")) return "deg/m";
      if (p.endsWith("_deg") || p.endsWith("_deg2")) return "deg";
      if (p.endsWith("_m") || p.endsWith("_m2")) return "m";
      if (p.endsWith("_s")) return "s";
    }
    return "";
  }
  // a metric's value shown by its unit (completeness, a fraction, as a percentage)
  function fmtMetric(v, key) {
    const u = unitOfKey(key);
    const last = String(key).split(".").pop();
    if (u === "%" && (last === "completeness" || last === "matched_fraction") && typeof v === "number") return fixedU(100 * v, "%");
    if (/^n(_|$)/.test(last) || last === "matched") return v === null || v === undefined ? "–" : String(v);
    return fixedU(v, u);
  }
  const DEG = 180 / Math.PI;
  function swatch(c) { return el("span", { class: "swatch", style: "background:" + c }); }
  function colourOf(name) { return (D.colours && D.colours[name]) || "#555"; }
  function hexA(hex, a) {
    const h = hex.replace("#", "");
    const r = parseInt(h.slice(0, 2), 16), g = parseInt(h.slice(2, 4), 16), b = parseInt(h.slice(4, 6), 16);
    return "rgba(" + r + "," + g + "," + b + "," + a + ")";
  }
  function rgbOf(hex) {
    const h = hex.replace("#", "");
    return [parseInt(h.slice(0, 2), 16), parseInt(h.slice(2, 4), 16), parseInt(h.slice(4, 6), 16)];
  }
  function wrap(a) { return Math.atan2(Math.sin(a), Math.cos(a)); }
  function guarded(name, fn) {
    try { fn(); } catch (err) {
      console.error("report section " + name + " failed:", err);
      const s = $("section-" + name);
      if (s) s.append(el("p", { class: "note", text: "This section could not be drawn: " + err.message }));
    }
  }

  // ------------------------------------------------------------------------------------------- data
  const T = unpack(D.t) || new Float32Array(0);
  const N = T.length;
  const SOLUTIONS = D.solutions || [];
  const POSES = {};      // body poses at scan times, N*3
  const LASER = {};      // laser poses at scan times, N*3
  const mount = D.laser_mount || [0, 0, 0];
  for (const name of Object.keys(D.poses || {})) {
    const p = unpack(D.poses[name]);
    POSES[name] = p;
    const l = new Float32Array(p.length);
    for (let k = 0; k < N; k++) {
      const x = p[3 * k], y = p[3 * k + 1], th = p[3 * k + 2];
      const c = Math.cos(th), s = Math.sin(th);
      l[3 * k] = x + c * mount[0] - s * mount[1];
      l[3 * k + 1] = y + s * mount[0] + c * mount[1];
      l[3 * k + 2] = th + mount[2];
    }
    LASER[name] = l;
  }
  const GT = POSES["ground-truth"] ? "ground-truth" : null;
  // the pose stream that frames the views: ground truth, else the solution the report chose (the most accurate)
  const REF = GT || ((D.reference && POSES[D.reference.map_solution]) ? D.reference.map_solution : null) || SOLUTIONS.find((s) => POSES[s]) || null;

  // scans as local (laser frame) points; NaN where the beam had no valid return
  let B = 0, LX = null, LY = null, CM = null;
  if (D.scans) {
    B = D.scans.beams;
    CM = unpack(D.scans.ranges_cm);
    LX = new Float32Array(N * B); LY = new Float32Array(N * B);
    const ca = new Float32Array(B), sa = new Float32Array(B);
    for (let j = 0; j < B; j++) {
      const a = D.scans.angle_min + j * D.scans.angle_increment;
      ca[j] = Math.cos(a); sa[j] = Math.sin(a);
    }
    for (let i = 0, n = N * B; i < n; i++) {
      const r = CM[i] * 0.01, j = i % B;
      if (CM[i] === 0) { LX[i] = NaN; LY[i] = NaN; } else { LX[i] = r * ca[j]; LY[i] = r * sa[j]; }
    }
  }
  const SCAN_RATE = N > 1 ? (N - 1) / Math.max(1e-9, T[N - 1] - T[0]) : 10;

  function indexOfTime(t) {
    if (!N) return 0;
    let lo = 0, hi = N - 1;
    while (hi - lo > 1) { const m = (lo + hi) >> 1; if (T[m] < t) lo = m; else hi = m; }
    return Math.abs(T[lo] - t) <= Math.abs(T[hi] - t) ? lo : hi;
  }

  // ------------------------------------------------------------------------------------------- map geometry
  function worldPointsBounds(name, step) {
    const lp = LASER[name];
    const xs = [], ys = [];
    if (lp && LX) {
      for (let k = 0; k < N; k += step) {
        const x = lp[3 * k], y = lp[3 * k + 1], th = lp[3 * k + 2];
        if (!isFinite(x)) continue;
        const c = Math.cos(th), s = Math.sin(th);
        for (let j = 0; j < B; j += 2) {
          const i = k * B + j, lx = LX[i], ly = LY[i];
          if (lx !== lx) continue;
          xs.push(x + c * lx - s * ly); ys.push(y + s * lx + c * ly);
        }
      }
    }
    if (lp) for (let k = 0; k < N; k++) if (isFinite(lp[3 * k])) { xs.push(lp[3 * k]); ys.push(lp[3 * k + 1]); }
    let b = null;
    if (xs.length) {
      const q = (arr, f) => { const a = Float64Array.from(arr).sort(); return a[Math.min(a.length - 1, Math.max(0, Math.floor(f * (a.length - 1))))]; };
      b = { x0: q(xs, 0.003), x1: q(xs, 0.997), y0: q(ys, 0.003), y1: q(ys, 0.997) };
    }
    if (D.walls && D.walls.length && name === REF) {   // the world's walls are trusted whole, not trimmed
      const wb = { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity };
      for (const w of D.walls) { wb.x0 = Math.min(wb.x0, w[0], w[2]); wb.x1 = Math.max(wb.x1, w[0], w[2]); wb.y0 = Math.min(wb.y0, w[1], w[3]); wb.y1 = Math.max(wb.y1, w[1], w[3]); }
      b = b ? unionBounds(b, wb) : wb;
    }
    return b || { x0: -1, x1: 1, y0: -1, y1: 1 };
  }
  function unionBounds(a, b) {
    return { x0: Math.min(a.x0, b.x0), x1: Math.max(a.x1, b.x1), y0: Math.min(a.y0, b.y0), y1: Math.max(a.y1, b.y1) };
  }
  function makeView(bounds, W, H, margin) {
    const bw = Math.max(1e-3, bounds.x1 - bounds.x0), bh = Math.max(1e-3, bounds.y1 - bounds.y0);
    const m = margin === undefined ? 0.05 : margin;
    const scale = Math.min(W / (bw * (1 + 2 * m)), H / (bh * (1 + 2 * m)));
    const cx = 0.5 * (bounds.x0 + bounds.x1), cy = 0.5 * (bounds.y0 + bounds.y1);
    return {
      W, H, scale,
      px: (x) => W / 2 + (x - cx) * scale,
      py: (y) => H / 2 - (y - cy) * scale,
    };
  }
  // add scans [k0, k1] of `name` to a hit-count grid (W*H)
  function rasterize(counts, view, name, k0, k1, step) {
    const lp = LASER[name];
    if (!lp || !LX) return;
    const W = view.W, H = view.H, sc = view.scale;
    const ox = view.px(0), oy = view.py(0);
    for (let k = k0; k <= k1; k += step) {
      const x = lp[3 * k], y = lp[3 * k + 1], th = lp[3 * k + 2];
      if (!isFinite(x) || !isFinite(th)) continue;
      const c = Math.cos(th), s = Math.sin(th);
      const base = k * B;
      for (let j = 0; j < B; j++) {
        const lx = LX[base + j];
        if (lx !== lx) continue;
        const ly = LY[base + j];
        const u = (ox + (x + c * lx - s * ly) * sc) | 0;
        const v = (oy - (y + s * lx + c * ly) * sc) | 0;
        if (u < 0 || v < 0 || u >= W || v >= H) continue;
        const idx = v * W + u;
        if (counts[idx] < 65535) counts[idx]++;
      }
    }
  }
  function densityImage(ctx, counts, W, H, hex, strength) {
    const img = ctx.createImageData(W, H);
    const px = img.data;
    const [r, g, b] = rgbOf(hex);
    const norm = 1 / Math.log(1 + 8);
    const st = strength === undefined ? 1 : strength;
    for (let i = 0, n = W * H; i < n; i++) {
      const c = counts[i];
      if (!c) continue;
      const a = Math.min(1, 0.3 + 0.7 * Math.log(1 + c) * norm) * st;
      const o = 4 * i;
      px[o] = r; px[o + 1] = g; px[o + 2] = b; px[o + 3] = (a * 255) | 0;
    }
    return img;
  }
  function offscreen(W, H) { const c = document.createElement("canvas"); c.width = W; c.height = H; return c; }
  function drawWalls(ctx, view, colour, width) {
    if (!D.walls) return;
    ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.beginPath();
    for (const w of D.walls) { ctx.moveTo(view.px(w[0]), view.py(w[1])); ctx.lineTo(view.px(w[2]), view.py(w[3])); }
    ctx.stroke();
  }
  function drawPath(ctx, view, name, k1, colour, width) {
    const p = POSES[name];
    if (!p) return;
    ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.beginPath();
    let pen = false;
    for (let k = 0; k <= k1 && k < N; k++) {
      const x = p[3 * k], y = p[3 * k + 1];
      if (!isFinite(x)) { pen = false; continue; }
      if (pen) ctx.lineTo(view.px(x), view.py(y)); else { ctx.moveTo(view.px(x), view.py(y)); pen = true; }
    }
    ctx.stroke();
  }
  function drawRobot(ctx, view, pose, colour, size) {
    const x = view.px(pose[0]), y = view.py(pose[1]), th = pose[2];
    ctx.save(); ctx.translate(x, y); ctx.rotate(-th);
    ctx.fillStyle = colour; ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(size, 0); ctx.lineTo(-0.6 * size, 0.6 * size); ctx.lineTo(-0.6 * size, -0.6 * size); ctx.closePath();
    ctx.fill(); ctx.stroke(); ctx.restore();
  }
  function scaleBar(ctx, view) {
    const target = 80 / view.scale;
    const p10 = Math.pow(10, Math.floor(Math.log10(target)));
    const len = [1, 2, 5, 10].map((m) => m * p10).filter((v) => v <= target).pop() || p10;
    const px = len * view.scale, x0 = 12, y0 = view.H - 12;
    ctx.strokeStyle = "#333"; ctx.lineWidth = 2; ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x0 + px, y0); ctx.stroke();
    ctx.fillStyle = "#333"; ctx.font = "11px sans-serif"; ctx.fillText(len + " m", x0, y0 - 5);
  }

  // ------------------------------------------------------------------------------------------- plots
  function niceTicks(lo, hi, n) {
    if (!(hi > lo)) { hi = lo + 1; }
    const span = hi - lo, step0 = span / Math.max(1, n);
    const p = Math.pow(10, Math.floor(Math.log10(step0)));
    const step = [1, 2, 2.5, 5, 10].map((m) => m * p).find((s) => s >= step0) || step0;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) out.push(Math.abs(v) < 1e-12 * step ? 0 : v);
    return out;
  }
  // draw a plot in region r = {x, y, w, h} of ctx; returns the axis mapping
  function plotRegion(ctx, r, o) {
    const L = 62, R = 10, Tm = o.title ? 18 : 8, Bm = o.xlabel ? 30 : 18;
    const x0 = r.x + L, x1 = r.x + r.w - R, y0 = r.y + Tm, y1 = r.y + r.h - Bm;
    let ymin = o.ymin, ymax = o.ymax;
    if (ymin === undefined || ymax === undefined) {
      let lo = Infinity, hi = -Infinity;
      for (const s of o.lines) for (let i = 0; i < s.y.length; i++) {
        const v = s.y[i];
        if (!isFinite(v) || (o.log && v <= 0)) continue;
        if (v < lo) lo = v; if (v > hi) hi = v;
      }
      if (!isFinite(lo)) { lo = o.log ? 1 : 0; hi = o.log ? 10 : 1; }
      if (ymin === undefined) ymin = o.log ? lo : Math.min(0, lo);
      if (ymax === undefined) ymax = hi;
    }
    let f = (v) => v;
    if (o.log) { f = (v) => Math.log10(Math.max(v, 1e-300)); }
    let fy0 = f(ymin), fy1 = f(ymax);
    if (!(fy1 > fy0)) { fy1 = fy0 + 1; }
    const pad = 0.05 * (fy1 - fy0); if (!o.log || true) { fy1 += pad; if (!o.log && ymin !== 0) fy0 -= pad; }
    const X = (v) => x0 + (v - o.xmin) / Math.max(1e-12, o.xmax - o.xmin) * (x1 - x0);
    const Y = (v) => y1 - (f(v) - fy0) / (fy1 - fy0) * (y1 - y0);
    ctx.save();
    ctx.fillStyle = "#fff"; ctx.fillRect(r.x, r.y, r.w, r.h);
    ctx.beginPath(); ctx.rect(x0, y0, x1 - x0, y1 - y0); ctx.clip();
    for (const b of o.bands || []) {
      ctx.fillStyle = b.color; const a = X(b.x0), z = X(b.x1);
      ctx.fillRect(a, y0, Math.max(1.5, z - a), y1 - y0);
    }
    ctx.strokeStyle = "#eceff2"; ctx.lineWidth = 1;
    const yt = o.log ? (() => { const a = []; for (let e = Math.floor(fy0); e <= Math.ceil(fy1); e++) a.push(Math.pow(10, e)); return a; })() : niceTicks(fy0, fy1, Math.max(2, Math.round((y1 - y0) / 40)));
    for (const v of yt) { const yy = Y(v); ctx.beginPath(); ctx.moveTo(x0, yy); ctx.lineTo(x1, yy); ctx.stroke(); }
    for (const s of o.lines) {
      ctx.strokeStyle = s.color; ctx.lineWidth = s.width || 1.3; ctx.setLineDash(s.dash || []);
      ctx.beginPath(); let pen = false;
      const n = s.y.length;
      for (let i = 0; i < n; i++) {
        const xv = s.x ? s.x[i] : i, yv = s.y[i];
        if (!isFinite(yv) || !isFinite(xv) || (o.log && yv <= 0)) { pen = false; continue; }
        const px = X(xv), py = Y(yv);
        if (pen) ctx.lineTo(px, py); else { ctx.moveTo(px, py); pen = true; }
      }
      ctx.stroke(); ctx.setLineDash([]);
      if (s.dots) {
        ctx.fillStyle = s.color;
        for (let i = 0; i < n; i++) { const xv = s.x ? s.x[i] : i, yv = s.y[i]; if (isFinite(yv) && (!o.log || yv > 0)) { ctx.beginPath(); ctx.arc(X(xv), Y(yv), 2.2, 0, 7); ctx.fill(); } }
      }
    }
    if (o.empty && !o.lines.some((l) => l.y.length)) {
      ctx.fillStyle = "#666"; ctx.font = "12px sans-serif"; ctx.textAlign = "center";
      ctx.fillText(o.empty, (x0 + x1) / 2, (y0 + y1) / 2); ctx.textAlign = "start";
    }
    for (const m of o.markers || []) {
      const xx = X(m.x);
      ctx.fillStyle = m.color; ctx.beginPath(); ctx.moveTo(xx, y0); ctx.lineTo(xx - 5, y0 - 0 + 9); ctx.lineTo(xx + 5, y0 + 9); ctx.closePath(); ctx.fill();
    }
    ctx.restore();
    ctx.strokeStyle = "#9aa3ad"; ctx.lineWidth = 1; ctx.strokeRect(x0, y0, x1 - x0, y1 - y0);
    ctx.fillStyle = "#333"; ctx.font = "11px sans-serif"; ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (const v of yt) { const yy = Y(v); if (yy >= y0 - 1 && yy <= y1 + 1) ctx.fillText(o.log ? "1e" + Math.round(Math.log10(v)) : fmtTick(v), x0 - 4, yy); }
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (const v of niceTicks(o.xmin, o.xmax, Math.max(2, Math.round((x1 - x0) / 90)))) ctx.fillText(fmtTick(v), X(v), y1 + 3);
    if (o.xlabel) ctx.fillText(o.xlabel, (x0 + x1) / 2, y1 + 16);
    if (o.title) { ctx.textAlign = "left"; ctx.textBaseline = "top"; ctx.font = "600 12px sans-serif"; ctx.fillText(o.title, x0, r.y + 2); }
    ctx.textAlign = "start"; ctx.textBaseline = "alphabetic";
    return { X, Y, x0, x1, y0, y1, xmin: o.xmin, xmax: o.xmax, toX: (px) => o.xmin + (px - x0) / (x1 - x0) * (o.xmax - o.xmin) };
  }
  function fmtTick(v) {
    const a = Math.abs(v);
    if (a === 0) return "0";
    if (a >= 1e4 || a < 1e-2) return v.toExponential(0);
    return String(+v.toFixed(a < 1 ? 3 : a < 10 ? 2 : 1));
  }
  // cached plot canvases: the static part is drawn once, the cursor on top
  function cachedCanvas(canvas, drawBase) {
    const off = offscreen(canvas.width, canvas.height);
    const axes = drawBase(off.getContext("2d"));
    canvas._base = off; canvas._axes = axes;
    canvas.getContext("2d").drawImage(off, 0, 0);
    canvas.dataset.drawn = "1";
  }
  function drawCursor(canvas, t) {
    if (!canvas._base) return;
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.drawImage(canvas._base, 0, 0);
    const axesList = Array.isArray(canvas._axes) ? canvas._axes : [canvas._axes];
    ctx.strokeStyle = "#e0218a"; ctx.lineWidth = 1.5;
    for (const a of axesList) {
      if (!a) continue;
      const x = a.X(t);
      if (x < a.x0 || x > a.x1) continue;
      ctx.beginPath(); ctx.moveTo(x, a.y0); ctx.lineTo(x, a.y1); ctx.stroke();
    }
  }
  function clickToTime(canvas, ev) {
    const rect = canvas.getBoundingClientRect();
    const px = (ev.clientX - rect.left) * canvas.width / rect.width;
    const axesList = Array.isArray(canvas._axes) ? canvas._axes : [canvas._axes];
    const a = axesList[0];
    if (!a) return null;
    return Math.min(a.xmax, Math.max(a.xmin, a.toX(px)));
  }
  const TMIN = N ? T[0] : 0, TMAX = N ? T[N - 1] : 1;

  // ------------------------------------------------------------------------------------------- sections
  function buildHeader() {
    $("report-title").textContent = D.meta.title;
    document.title = D.meta.title;
    const v = D.meta.versions || {};
    $("page-footer").textContent = "navscope " + (v.navscope || "?") + " · generated " + D.meta.generated + " · run " + D.meta.run_dir;
  }

  function buildDataset() {
    const ds = D.dataset;
    const rows = [
      ["source", ds.source || "(in memory)"], ["format", ds.format], ["world", ds.world_name], ["seed", ds.seed],
      ["ground truth", ds.has_ground_truth ? "yes" : "no"], ["duration", fmtU(ds.duration, "s")],
      ["first scan stamp", (typeof ds.t0 === "number" ? ds.t0.toFixed(3) : "–") + " s (every time on this page is relative to it)"],
      ["solutions", SOLUTIONS.join(", ")],
      ["open in Foxglove", D.meta.foxglove_export],
    ];
    const t = $("dataset-table");
    for (const [k, v] of rows) t.append(el("tr", { "data-key": k }, [el("td", { text: k }), el("td", { text: v === null || v === undefined ? "–" : String(v) })]));
    const st = $("streams-table");
    st.append(el("tr", null, [el("th", { text: "stream" }), el("th", { text: "samples" }), el("th", { text: "rate (Hz)" }), el("th", { text: "detail" })]));
    for (const s of ds.streams || []) st.append(el("tr", { "data-stream": s.name }, [el("td", { text: s.name }), el("td", { class: "num", text: s.count }), el("td", { class: "num", text: fixedU(s.rate_hz, "Hz") }), el("td", { text: s.detail || "" })]));
  }

  function buildEvents() {
    const ev = D.events || [];
    if (!ev.length && !(D.dataset && D.dataset.world_name)) {   // a real log: no testbed, no section
      $("section-events").hidden = true;
      const link = document.querySelector('#toc a[href="#section-events"]'); if (link) link.hidden = true;
      return;
    }
    $("events-note").textContent = ev.length ? ev.length + " events recorded by the testbed (click one to move the timeline there). Times in seconds since the first scan, poses in metres and degrees." : "No testbed events (not a simulated dataset, or nothing happened).";
    const et = $("events-table");
    if (!ev.length) return;
    et.append(el("tr", null, ["kind", "start (s)", "end (s)", "where (x, y m; θ °)", "detail"].map((h) => el("th", { text: h }))));
    ev.forEach((e, i) => {
      const pose = e.pose ? fmtU(e.pose[0], "m") + ", " + fmtU(e.pose[1], "m") + (e.pose.length > 2 ? "; " + fmtU(e.pose[2] * DEG, "deg") : "") : "–";
      et.append(el("tr", { "data-event": i, "data-t-start": e.t_start, style: "cursor:pointer", onclick: () => setIndex(indexOfTime(e.t_start)) }, [
        el("td", null, [swatch((D.event_colours || {})[e.kind] || "#7f7f7f"), e.kind]), el("td", { class: "num", text: fixedU(e.t_start, "s") }), el("td", { class: "num", text: fixedU(e.t_end, "s") }),
        el("td", { text: pose }), el("td", { class: "sentence", text: e.sentence || "" }),
      ]));
    });
  }

  function metricsTable(table, t, bestMarks, grouped) {
    const groups = [];
    for (const c of t.columns) {
      const g = c.key.split(".")[0];
      if (!groups.length || groups[groups.length - 1].g !== g) groups.push({ g, n: 1 }); else groups[groups.length - 1].n++;
    }
    if (grouped) {
      table.append(el("tr", null, [el("th", { rowspan: 2, text: "solution" })].concat(groups.map((g) => el("th", { colspan: g.n, text: g.g })))));
      table.append(el("tr", null, t.columns.map((c) => el("th", { text: c.key.split(".").slice(1).join(".") || c.key }))));
    } else {
      table.append(el("tr", null, [el("th", { text: "solution" })].concat(t.columns.map((c) => el("th", { text: c.label, "data-metric": c.key })))));
    }
    const best = t.columns.map((c, j) => {
      if (!bestMarks) return null;
      const vals = t.rows.map((r) => r.values[j]).filter((v) => v !== null && isFinite(v));
      if (vals.length < 2) return null;
      return c.higher_better ? Math.max(...vals) : Math.min(...vals.map(Math.abs));
    });
    for (const r of t.rows) {
      table.append(el("tr", { "data-solution": r.solution }, [el("td", null, [swatch(colourOf(r.solution)), r.solution])].concat(
        r.values.map((v, j) => el("td", { class: "num" + (best[j] !== null && v !== null && Math.abs(v) === best[j] ? " best" : ""), "data-metric": t.columns[j].key, text: fmtMetric(v, t.columns[j].key) })))));
    }
  }

  function buildMetrics() {
    const m = D.metrics;
    const note = $("metrics-note");
    if (!m) { note.textContent = "This run has not been evaluated (run `navscope evaluate RUN`)."; return; }
    note.textContent = "Reference: " + ((D.reference && D.reference.text) || m.reference || "none") + "; ATE after " + (m.align || "–") + " alignment. Lengths in metres, angles in degrees. Best value per column highlighted (lowest; highest for completeness)." + (D.reference && D.reference.hint ? " Note: " + D.reference.hint + "." : "");
    for (const n of m.notes || []) $("section-metrics").insertBefore(el("p", { class: "note hint", "data-note": "alignment", text: n + "." }), note.nextSibling);
    metricsTable($("metrics-table"), m.headline, true, false);
    const det = el("details", { id: "metrics-all" }, [el("summary", { text: "all metrics (" + m.all.columns.length + " values per solution)" })]);
    const t = el("table", { id: "metrics-all-table", class: "grid numeric" });
    metricsTable(t, m.all, false, true);
    det.append(el("div", { class: "scroll" }, [t]));
    $("section-metrics").append(det);
  }

  let GT_BOUNDS = null;
  function buildMaps() {
    const grid = $("maps-grid");
    const names = [];
    if (GT) names.push(GT);
    for (const s of SOLUTIONS) if (s !== GT && LASER[s]) names.push(s);
    if (GT) { $("maps-title").textContent = "Ground-truth map and cumulative sensor maps"; $("maps-note").textContent = "Every scan placed at the pose each solution estimated (the map that solution would build), beside the map from ground truth. Darker = more returns in the cell."; }
    else $("maps-note").textContent = "No ground truth: every scan placed at the pose each solution estimated (the map that solution would build); the sharper the walls, the better the poses. Darker = more returns in the cell.";
    if (D.thinned) $("maps-note").textContent += " Note: " + D.thinned.note + ".";
    if (!LX || !names.length) { grid.append(el("p", { class: "note", text: "No scans in this run: no maps to draw." })); return; }
    GT_BOUNDS = worldPointsBounds(REF, 3);
    for (const name of names) {
      const b = name === REF ? GT_BOUNDS : unionBounds(GT_BOUNDS, worldPointsBounds(name, 6));
      const aspect = (b.y1 - b.y0) / Math.max(1e-6, b.x1 - b.x0);
      const W = 600, H = Math.round(Math.max(260, Math.min(600, W * aspect * 1.1)));
      const canvas = el("canvas", { width: W, height: H, "data-map": name, "data-figure": "map-" + name, class: "map-canvas" });
      const title = name === GT ? "ground truth" : name;
      grid.append(el("figure", { "data-map-figure": name }, [canvas, el("figcaption", null, [swatch(colourOf(name)), title + (name === GT ? ": scans placed by the true poses" : ": cumulative sensor map")])]));
      const view = makeView(b, W, H, 0.04);
      const ctx = canvas.getContext("2d");
      ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
      drawWalls(ctx, view, name === GT ? "#9aa3ad" : "#d5dae0", name === GT ? 2 : 1.5);
      const counts = new Uint16Array(W * H);
      rasterize(counts, view, name, 0, N - 1, 1);
      const off = offscreen(W, H);
      off.getContext("2d").putImageData(densityImage(ctx, counts, W, H, "#1d2228"), 0, 0);
      ctx.drawImage(off, 0, 0);
      if (GT && name !== GT) drawPath(ctx, view, GT, N - 1, hexA("#111111", 0.35), 1.2);
      drawPath(ctx, view, name, N - 1, colourOf(name), 1.6);
      scaleBar(ctx, view);
      canvas.dataset.drawn = "1";
    }
  }

  // the solution in focus (null = all): its line drawn strong, the others faint, only its singularities shaded
  const FOCUS = { name: null, selects: [], redraw: [] };
  function focusSelect(id) {
    const names = Array.from(new Set(SOLUTIONS.concat(Object.keys(D.errors || {}), Object.keys(D.series || {}))));
    const sel = el("select", { id, "aria-label": "solution in focus" }, [el("option", { value: "", text: "all solutions" })].concat(
      names.filter((n) => n !== GT).map((n) => el("option", { value: n, text: n }))));
    sel.addEventListener("change", () => setFocus(sel.value || null));
    FOCUS.selects.push(sel);
    return el("label", null, ["focus on ", sel]);
  }
  function setFocus(name) {
    FOCUS.name = name;
    for (const s of FOCUS.selects) if (s.value !== (name || "")) s.value = name || "";
    document.body.dataset.focus = name || "";
    const mapSel = $("timeline-solution");
    if (name && mapSel && LASER[name] && state.solution !== name) { mapSel.value = name; state.solution = name; if (TL) TL.cumK = -1; }
    for (const f of FOCUS.redraw) f();
    if (TL) render();
  }
  function lineStyle(name, width) {
    if (!FOCUS.name || FOCUS.name === name) return { color: colourOf(name), width: FOCUS.name ? width + 0.8 : width };
    return { color: "rgba(150,150,150,0.45)", width: 0.8 };
  }
  function focusedSingularities() {
    return (D.singularities || []).filter((s) => !FOCUS.name || s.solution === FOCUS.name);
  }
  function singularityBands() {
    const list = focusedSingularities();
    const a = list.length > 40 ? 0.08 : 0.16;
    return list.map((s) => ({ x0: s.t_start, x1: Math.max(s.t_end, s.t_start + 0.05), color: hexA(colourOf(s.solution), a) }));
  }
  function singularityMarkers() {
    return focusedSingularities().map((s) => ({ x: s.t_peak, color: colourOf(s.solution) }));
  }

  const CURSOR_CANVASES = [];
  function buildErrors() {
    const host = $("errors-plots");
    if (D.errors_kind === "per-pair") {
      const note = document.querySelector("#section-errors .note");
      if (note) note.textContent = "Errors per scan pair against the reference built from the scans: each solution's motion between two consecutive scans against the reference's (along and across its heading; the reference's own uncertainty and the pairs it does not score are in RUN/reference/pairs.parquet). Shaded bands are the incidents' windows. Times in seconds since the first scan. Click a plot to move the timeline there.";
    }
    const names = Object.keys(D.errors || {});
    if (!names.length) {
      const rel = D.reference && D.reference.kind === "relations";
      const fig = (D.figures || []).some((f) => f.name === "errors");
      host.append(el("p", { class: "note", text: rel ? "No error series over time: this log has no ground truth, only relations (pairs of stamps)." + (fig ? " The error of each local relation over time is the figure errors under Figures." : "") : "No error series (the run has no ground truth or has not been evaluated)." }));
      return;
    }
    const legend = $("errors-legend");
    legend.append(focusSelect("errors-focus"));
    for (const n of names) legend.append(el("span", { class: "item", "data-solution": n }, [swatch(colourOf(n)), n]));
    const cache = {};
    for (const n of names) {
      cache[n] = {};
      const tt = unpack(D.errors[n].t);
      for (const c of Object.keys(D.errors[n].y)) cache[n][c] = { t: tt, y: unpack(D.errors[n].y[c]) };
    }
    for (const col of D.error_columns) {
      const have = names.filter((n) => cache[n][col.key]);
      if (!have.length) continue;
      let xmin = TMIN, xmax = TMAX;
      if (!N) { xmin = Math.min(...have.map((n) => cache[n][col.key].t[0])); xmax = Math.max(...have.map((n) => { const t = cache[n][col.key].t; return t[t.length - 1]; })); }
      const canvas = el("canvas", { id: "errors-" + col.key, width: 1100, height: 210, "data-figure": "errors-" + col.key });
      host.append(canvas);
      const draw = () => {
        // the focused solution last, on top
        const order = have.filter((n) => n !== FOCUS.name).concat(have.filter((n) => n === FOCUS.name));
        const lines = order.map((n) => Object.assign({ x: cache[n][col.key].t, y: cache[n][col.key].y }, lineStyle(n, 1.3)));
        cachedCanvas(canvas, (ctx) => plotRegion(ctx, { x: 0, y: 0, w: canvas.width, h: canvas.height }, {
          xmin, xmax, lines, bands: singularityBands(), title: col.label, xlabel: "time (s)", markers: singularityMarkers(),
        }));
        if (N) drawCursor(canvas, T[state.index]);
      };
      draw();
      FOCUS.redraw.push(draw);
      canvas.addEventListener("click", (ev) => { const t = clickToTime(canvas, ev); if (t !== null) setIndex(indexOfTime(t)); });
      CURSOR_CANVASES.push(canvas);
    }
  }

  // ------------------------------------------------------------------------------------------- singularities
  const VARIANT_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#17becf", "#e377c2", "#bcbd22"];
  function variantColour(v, i) { return (D.colours && D.colours["vo-" + v]) || VARIANT_COLOURS[i % VARIANT_COLOURS.length]; }
  let currentDrill = null, currentVariant = null;

  function levelSpan(level) { return el("span", { class: "level-" + (level || "low"), text: level || "–" }); }
  function incidentById(id) { return (D.incidents || []).find((x) => x.id === id) || null; }
  function whereText(x, y) { return x === null || x === undefined || y === null || y === undefined ? "–" : "(" + fixedU(x, "m") + ", " + fixedU(y, "m") + ") m"; }
  function whenText(a, b) { return a === null || a === undefined ? "–" : fixedU(a, "s") + (b !== undefined && b !== null && b - a >= 0.05 ? "–" + fixedU(b, "s") : "") + " s"; }

  // ------------------------------------------------------------------------------------------- summary (first screen)
  function buildSummary() {
    const ref = D.reference || { text: "none" };
    const rp = $("summary-reference");
    rp.dataset.reference = ref.kind || "none";
    rp.append(el("b", { text: "Reference: " }), ref.text + ". ");
    if (ref.hint) rp.append(el("span", { class: "hint", text: "Note: " + ref.hint + "." }));
    const rows = D.summary || [];
    const t = $("summary-table");
    const al = rows.map((r) => r.accuracy && r.accuracy.alignment).find((a) => a);
    const accHead = al ? "accuracy (" + al + " aligned)" : (rows.some((r) => r.accuracy && r.accuracy.key === "relations.local.trans_m.mean") ? "accuracy (local relations, no alignment)" : "accuracy");
    t.append(el("tr", null, ["solution", accHead, "verdict", "worst incident: when, where", "why"].map((h) => el("th", { text: h }))));
    for (const r of rows) {
      const w = r.worst;
      const acc = el("td", { class: "acc wrap", title: r.accuracy.detail || "" }, [r.accuracy.text || "–"]);
      if (r.accuracy.detail) acc.append(el("div", { class: "small", text: r.accuracy.detail }));
      const solCell = el("td", { class: "sol" }, [swatch(colourOf(r.solution)), r.solution]);
      if (r.best) solCell.append(el("div", { class: "small best-mark", text: "best on this run" }));
      const counts = r.n_incidents ? r.n_incidents + " incident" + (r.n_incidents > 1 ? "s" : "") + ": " + r.n_high + " high, " + r.n_medium + " med., " + r.n_low + " low" : "";
      const cells = [solCell, acc,
        el("td", { class: "acc" }, [el("span", { class: "verdict verdict-" + r.verdict, text: r.verdict }), el("div", { class: "small", text: r.because }),
          counts ? el("div", { class: "small counts", text: counts }) : null])];
      if (w) {
        const incCell = el("td", { class: "inc acc", title: w.cost ? w.cost.how + ", against the " + w.cost.kind : "" }, [el("b", { text: w.id + " " }), whenText(w.t_start, w.t_end),
          el("div", { class: "small" }, [levelSpan(w.level), " " + whereText(w.x, w.y)])]);
        if (w.cost_text) incCell.append(el("div", { class: "small cost", "data-cost": w.cost ? w.cost.pos_m : null, text: w.cost_text }));
        cells.push(incCell, el("td", { class: "inc why", "data-cause": w.cause }, [w.why]));
      } else if (r.failed) cells.push(el("td", { colspan: 2, class: "inc why failure", text: r.failure }));
      else cells.push(el("td", { colspan: 2, class: "small", text: r.n_incidents ? "–" : "no incident" }));
      const tr = el("tr", { "data-solution": r.solution, "data-verdict": r.verdict, "data-best": r.best ? "1" : null, "data-incident-id": w ? w.id : null }, cells);
      if (w) for (const c of tr.querySelectorAll("td.inc")) c.addEventListener("click", () => selectIncident(w.id, true));
      t.append(tr);
    }
    const inc = D.incidents || [];
    const hi = inc.filter((i) => i.level === "high").length, me = inc.filter((i) => i.level === "medium").length;
    const best = rows.find((r) => r.best);
    const costKinds = ref.cost_kinds || [];
    const rule = (best ? "Best on this run: " + best.solution + " (" + best.accuracy.text + "). " : "") + "Rows best first. Verdict " + (ref.verdict_rule || "") + (ref.path_length_m ? " (path " + fmtU(ref.path_length_m, "m") + ")" : "") + ". " +
      "Each solution's worst incident is the one that cost it most" + (costKinds.length ? " (the error it added against the " + costKinds.join(" or ") + ")" : " (no reference: the most severe of its own findings)") + ", with its own cause and level. ";
    $("summary-note").textContent = rule + (inc.length ? inc.length + " incidents (" + hi + " high, " + me + " medium, " + (inc.length - hi - me) + " low); times in seconds since the first scan. Click an incident (here or on the map) for its drill-down." :
      (D.has_singularities_file ? "No incident was found in this run." : "No singularity analysis in this run (run `navscope singularities RUN`)."));
    drawSummaryMap();
  }

  let SUMMARY_MARKERS = [];
  function drawSummaryMap() {
    const canvas = $("summary-map");
    const ctx = canvas.getContext("2d");
    const names = SOLUTIONS.filter((s) => POSES[s]);
    let b = null;
    const addB = (x, y) => { if (!isFinite(x) || !isFinite(y)) return; if (!b) b = { x0: x, x1: x, y0: y, y1: y }; else { b.x0 = Math.min(b.x0, x); b.x1 = Math.max(b.x1, x); b.y0 = Math.min(b.y0, y); b.y1 = Math.max(b.y1, y); } };
    const frame = GT || REF;
    if (D.walls && D.walls.length) for (const w of D.walls) { addB(w[0], w[1]); addB(w[2], w[3]); }
    if (frame) { const p = POSES[frame]; for (let k = 0; k < N; k++) addB(p[3 * k], p[3 * k + 1]); }
    for (const i of D.incidents || []) addB(i.x, i.y);
    if (!b) b = { x0: -1, x1: 1, y0: -1, y1: 1 };
    const aspect = (b.y1 - b.y0) / Math.max(1e-6, b.x1 - b.x0);
    canvas.height = Math.round(Math.max(260, Math.min(470, canvas.width * aspect * 1.08)));
    const view = makeView(b, canvas.width, canvas.height, 0.06);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (D.walls) drawWalls(ctx, view, "#b8c0c8", 1.5);
    else if (frame && LX) {   // no world file: the map the reference solution builds
      const counts = new Uint16Array(canvas.width * canvas.height);
      rasterize(counts, view, frame, 0, N - 1, 2);
      ctx.putImageData(densityImage(ctx, counts, canvas.width, canvas.height, "#5b6570", 0.75), 0, 0);
    }
    // with ground truth every path in its colour over it; without, the frame's own path stands out
    for (const s of names) if (s !== GT && (GT || s !== frame)) drawPath(ctx, view, s, N - 1, hexA(colourOf(s), GT ? 0.85 : 0.3), GT ? 1.4 : 0.9);
    if (GT) drawPath(ctx, view, GT, N - 1, colourOf(GT), 2.4);
    else if (frame) drawPath(ctx, view, frame, N - 1, colourOf(frame), 1.8);
    SUMMARY_MARKERS = [];
    const inc = (D.incidents || []).slice().sort((a, c) => (a.severity || 0) - (c.severity || 0));
    for (const i of inc) {
      if (i.x === null || i.y === null || i.x === undefined) continue;
      const x = view.px(i.x), y = view.py(i.y);
      const r = i.level === "high" ? 7 : i.level === "medium" ? 5.5 : 4;
      ctx.beginPath(); ctx.arc(x, y, r, 0, 7);
      ctx.fillStyle = hexA((D.level_colours || {})[i.level] || "#5b7083", i.level === "low" ? 0.55 : 0.9); ctx.fill();
      ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5; ctx.stroke();
      if (i.level !== "low") { ctx.fillStyle = "#222"; ctx.font = "600 11px sans-serif"; ctx.fillText(i.id, x + r + 2, y - r); }
      SUMMARY_MARKERS.push({ id: i.id, x, y, r });
    }
    scaleBar(ctx, view);
    canvas.dataset.markers = JSON.stringify(SUMMARY_MARKERS.map((m) => ({ id: m.id, x: +m.x.toFixed(1), y: +m.y.toFixed(1) })));
    canvas.dataset.drawn = "1";
    const cap = $("summary-map-caption");
    cap.append(GT ? el("span", { class: "item" }, [swatch(colourOf(GT)), "ground truth · "]) : (frame ? "no ground truth: the map of " + frame + "'s poses, the most accurate by the reference · " : ""));
    cap.append("each solution's path in its colour · incidents: ");
    for (const l of ["high", "medium", "low"]) cap.append(el("span", { class: "item" }, [swatch((D.level_colours || {})[l] || "#777"), l + " "]));
    canvas.addEventListener("click", (ev) => {
      const rect = canvas.getBoundingClientRect();
      const px = (ev.clientX - rect.left) * canvas.width / rect.width, py = (ev.clientY - rect.top) * canvas.height / rect.height;
      let best = null, bd = 14;
      for (const m of SUMMARY_MARKERS) { const d = Math.hypot(m.x - px, m.y - py) - m.r; if (d < bd) { bd = d; best = m; } }
      if (best) selectIncident(best.id, true);
    });
    canvas.addEventListener("mousemove", (ev) => {
      const rect = canvas.getBoundingClientRect();
      const px = (ev.clientX - rect.left) * canvas.width / rect.width, py = (ev.clientY - rect.top) * canvas.height / rect.height;
      const hit = SUMMARY_MARKERS.find((m) => Math.hypot(m.x - px, m.y - py) <= m.r + 6);
      const i = hit ? incidentById(hit.id) : null;
      canvas.title = i ? i.id + " at " + whenText(i.t_start, i.t_end) + ", " + i.cause + ": " + i.why + " (" + i.solutions.join(", ") + ")" : "";
    });
  }

  // ------------------------------------------------------------------------------------------- incidents
  function buildIncidents() {
    const list = D.incidents || [];
    const note = $("incidents-note");
    if (!D.has_singularities_file) { note.textContent = "No singularity analysis in this run (run `navscope singularities RUN`)."; return; }
    if (!list.length) { note.textContent = "No incident was found in this run."; return; }
    const nLow = list.filter((i) => i.level === "low").length;
    note.textContent = list.length + " incidents: windows in which one or more solutions broke, merged across solutions. Click one: the timeline jumps to it and the drill-down below shows its scan pair as every variant matches it." + (D.drill_note ? " Note: " + D.drill_note + "." : "");
    const table = $("incident-table");
    table.append(el("tr", null, ["id", "when (s)", "where (x, y m)", "cause", "why", "level", "severity", "solutions", "detectors"].map((h) => el("th", { text: h }))));
    const rows = list.map((s) => el("tr", {
        "data-incident-id": s.id, "data-t-peak": s.t_peak, "data-k": s.k, "data-level": s.level, "data-cause": s.cause,
        onclick: () => selectIncident(s.id, false),
      }, [
        el("td", { text: s.id }), el("td", { class: "num", text: whenText(s.t_start, s.t_end).replace(" s", "") }),
        el("td", { text: whereText(s.x, s.y).replace(" m", "") }),
        el("td", { text: s.cause + (s.axis ? " (" + s.axis + ")" : "") }), el("td", { class: "why", text: s.why }),
        el("td", null, [levelSpan(s.level)]), el("td", { class: "num", text: fixedU(s.severity, "severity") }),
        el("td", { class: "sols" }, s.solutions.map((n) => el("span", { class: "item", title: n }, [swatch(colourOf(n)), n + " "]))),
        el("td", { text: (s.detectors || []).join(", ") }),
      ]));
    const fLow = el("input", { type: "checkbox", id: "incident-show-low" });
    const fCause = el("select", { id: "incident-filter-cause" }, [el("option", { value: "", text: "every cause" })].concat(Array.from(new Set(list.map((s) => s.cause))).sort().map((v) => el("option", { value: v, text: v }))));
    const fSort = el("select", { id: "incident-sort" }, [el("option", { value: "time", text: "by time" }), el("option", { value: "severity", text: "by severity" })]);
    const apply = () => {
      const idx = list.map((_, i) => i).filter((i) => (fLow.checked || list[i].level !== "low" || list[i].id === state.incident) && (!fCause.value || list[i].cause === fCause.value));
      if (fSort.value === "severity") idx.sort((a, b) => (list[b].severity || 0) - (list[a].severity || 0)); else idx.sort((a, b) => list[a].t_start - list[b].t_start);
      for (const r of rows) r.remove();
      for (const i of idx) table.append(rows[i]);
      $("incident-count").textContent = idx.length + " of " + list.length + " shown";
    };
    INCIDENT_FILTER.apply = apply;
    for (const f of [fLow, fCause, fSort]) f.addEventListener("change", apply);
    table.parentNode.before(el("div", { class: "timeline-controls", id: "incident-filters" }, [
      el("label", null, [fLow, " show the " + nLow + " low-level incidents"]), el("label", null, [fCause]), el("label", null, ["order ", fSort]), el("span", { id: "incident-count", class: "note" })]));
    if (nLow === list.length) fLow.checked = true;
    apply();
    const sel = el("select", { id: "timeline-incident", "aria-label": "jump to an incident" }, [el("option", { value: "", text: "jump to an incident…" })]);
    list.forEach((s) => sel.append(el("option", { value: s.id, text: s.id + " " + fmtU(s.t_start, "s") + " " + s.cause + " (" + s.level + ")" })));
    sel.addEventListener("change", () => { if (sel.value) selectIncident(sel.value, false); });
    document.querySelector(".timeline-controls").append(el("label", null, [sel]));
  }
  const INCIDENT_FILTER = { apply: null };

  function selectIncident(id, scroll) {
    const s = incidentById(id);
    if (!s) return;
    state.incident = id;
    if (INCIDENT_FILTER.apply) INCIDENT_FILTER.apply();
    for (const tr of document.querySelectorAll("#incident-table tr.selected")) tr.classList.remove("selected");
    const row = document.querySelector('#incident-table tr[data-incident-id="' + CSS.escape(id) + '"]');
    if (row) row.classList.add("selected");
    const sel = $("timeline-incident"); if (sel && sel.value !== id) sel.value = id;
    setIndex(s.k !== undefined ? s.k : indexOfTime(s.t_peak));
    showDrill(s);
    if (scroll) $("drilldown").scrollIntoView({ block: "start" });
  }
  function selectMark(markId) {
    const m = (D.singularities || []).find((x) => x.id === markId);
    if (m) selectIncident(m.incident, false);
  }

  function scanLocal(k) {
    const pts = [];
    for (let j = 0; j < B; j++) { const i = k * B + j; pts.push(LX[i] === LX[i] ? [LX[i], LY[i]] : null); }
    return pts;
  }
  function movePts(pts, pose) {
    const c = Math.cos(pose[2]), s = Math.sin(pose[2]);
    return pts.map((p) => p ? [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]] : null);
  }
  function drawPair(canvas, model, data, corr, title) {
    const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
    const xs = [], ys = [];
    for (const p of model.concat(data)) if (p) { xs.push(p[0]); ys.push(p[1]); }
    xs.push(0); ys.push(0);
    const q = (a, f) => { const s = Float64Array.from(a).sort(); return s[Math.floor(f * (s.length - 1))]; };
    const view = makeView({ x0: q(xs, 0.01), x1: q(xs, 0.99), y0: q(ys, 0.01), y1: q(ys, 0.99) }, W, H - 16, 0.06);
    const py = (y) => view.py(y) + 16;
    ctx.strokeStyle = "rgba(44,160,44,0.75)"; ctx.lineWidth = 1;
    ctx.beginPath();
    const cr = corr ? unpack(corr) : new Int16Array(0);
    for (let i = 0; i + 2 < cr.length; i += 3) { const p = data[cr[i]]; if (!p) continue; ctx.moveTo(view.px(p[0]), py(p[1])); ctx.lineTo(view.px(cr[i + 1] / 100), py(cr[i + 2] / 100)); }
    ctx.stroke();
    ctx.fillStyle = "#7a8794";
    for (const p of model) if (p) ctx.fillRect(view.px(p[0]) - 2.5, py(p[1]) - 2.5, 5, 5);
    ctx.fillStyle = "#d62728";
    for (const p of data) if (p) { ctx.beginPath(); ctx.arc(view.px(p[0]), py(p[1]), 1.4, 0, 7); ctx.fill(); }
    drawRobot(ctx, { px: view.px, py: py }, [0, 0, 0], "#555", 7);
    ctx.fillStyle = "#333"; ctx.font = "600 12px sans-serif"; ctx.fillText(title, 6, 13);
    ctx.font = "11px sans-serif"; ctx.fillStyle = "#7a8794"; ctx.fillText("■ model (k-1)", W - 190, 13); ctx.fillStyle = "#d62728"; ctx.fillText("● data (k)", W - 100, 13);
    scaleBar(ctx, { scale: view.scale, H: H });
    canvas.dataset.drawn = "1";
  }

  function showDrill(s) {
    const box = $("drilldown");
    box.hidden = false;
    box.dataset.incidentId = s.id;
    const d = s.drill ? D.drills[s.drill] : null;
    $("drill-title").textContent = "Drill-down: " + s.id + ", " + s.cause + " at " + whenText(s.t_start, s.t_end) + ", " + whereText(s.x, s.y) + (d ? " — scan pair (" + (d.k - 1) + ", " + d.k + ")" : "");
    $("drill-incident").textContent = "Why: " + s.why + ". Level " + s.level + ", severity " + fixedU(s.severity, "severity") + "; seen by " + s.solutions.join(", ") + " (" + (s.detectors || []).join(", ") + ")." +
      (s.stressors && s.stressors.length ? " Stressors: " + s.stressors.map((x) => typeof x === "string" ? x : JSON.stringify(x)).join(", ") + "." : "");
    const ds = $("drill-solutions"); ds.innerHTML = "";
    const ev = s.evidence || {};
    const evKeys = Object.keys(ev);
    ds.append(el("tr", null, ["solution", "window (s)", "level", "severity", "cause", "indicators"].map((h) => el("th", { text: h }))));
    for (const r of s.per_solution || []) ds.append(el("tr", { "data-solution": r.solution }, [el("td", null, [swatch(colourOf(r.solution)), r.solution]),
      el("td", { class: "num", text: whenText(r.t_start, r.t_end).replace(" s", "") }), el("td", null, [levelSpan(r.level)]), el("td", { class: "num", text: fixedU(r.severity, "severity") }),
      el("td", { text: r.cause }), el("td", { text: (r.indicators || []).join(", ") })]));
    if (evKeys.length) {
      ds.append(el("tr", null, [el("th", { text: "evidence" }), el("th", { text: "value" }), el("th", { text: "baseline" }), el("th", { text: "scale" }), el("th", { colspan: 2, text: "" })]));
      for (const k of evKeys) { const e = ev[k] || {}; ds.append(el("tr", { "data-evidence": k }, [el("td", { text: k + (e.unit && e.unit !== "1" ? " (" + e.unit + ")" : "") }), el("td", { class: "num", text: fixedU(e.value, "") }), el("td", { class: "num", text: fixedU(e.baseline, "") }), el("td", { class: "num", text: fixedU(e.scale, "") }), el("td", { colspan: 2 })])); }
    }
    if (!d) {
      box.dataset.pair = "";
      $("drill-note").textContent = "No drill-down stored for this incident (only the most severe pairs are kept, or the run has no scans).";
      for (const id of ["drill-before", "drill-after", "drill-corr", "drill-conv", "drill-dmax"]) { const c = $(id); c.getContext("2d").clearRect(0, 0, c.width, c.height); }
      $("drill-variants").innerHTML = ""; $("drill-table").innerHTML = "";
      return;
    }
    box.dataset.pair = (d.k - 1) + "," + d.k;
    currentDrill = d;
    const variants = Object.keys(d.variants);
    const sourceNote = variants.some((v) => d.variants[v].source === "run") ? " Traces from the run's records." : " Every variant re-run on this pair.";
    const nValid = (k) => { let n = 0; for (let j = 0; j < B; j++) if (LX && LX[k * B + j] === LX[k * B + j]) n++; return n; };
    const nm = nValid(d.k - 1), nd = nValid(d.k);
    const poseText = (p) => fmtU(p[0], "m") + ", " + fmtU(p[1], "m") + ", " + fmtU(p[2] * DEG, "deg");
    $("drill-note").textContent = "Valid returns: model scan " + nm + ", data scan " + nd + " of " + B + (nd < 3 || nm < 3 ? " (too few to match: a sensor dropout or an open space)" : "") + ". Initial guess: " + (d.guess_source || "–") + " (" + poseText(d.guess) + ")." +
      (d.reference ? " Ground-truth relative pose: (" + poseText(d.reference) + ")." : " No ground truth: no convergence reference.") + sourceNote +
      " Correspondences are re-associated at the pose shown with the iteration's threshold.";
    const vb = $("drill-variants"); vb.innerHTML = "";
    const ws = s.worst_solution || "";
    const preferred = ws.startsWith("vo-") && d.variants[ws.slice(3)] ? ws.slice(3) : variants.find((v) => d.variants[v].pose);
    variants.forEach((v, i) => {
      vb.append(el("button", { type: "button", "data-variant": v, style: "border-left: 4px solid " + variantColour(v, i), onclick: () => { currentVariant = v; drawDrill(); } , text: v }));
    });
    currentVariant = preferred;
    drawDrill();
    // per-iteration plots of every variant
    const corrLines = [], convLines = [], dmaxLines = [];
    let itmax = 1;
    variants.forEach((v, i) => {
      const e = d.variants[v];
      if (!e.trace || !e.trace.n_valid) return;
      const n = e.trace.n_valid.length; itmax = Math.max(itmax, n);
      const it = Array.from({ length: n }, (_, j) => j + 1);
      corrLines.push({ x: it, y: e.trace.n_valid, color: variantColour(v, i), width: 1.8, dots: true });
      if (e.trace.dmax) dmaxLines.push({ x: it, y: e.trace.dmax, color: variantColour(v, i), width: 1.8, dots: true });
      if (e.trace.mean_dist) dmaxLines.push({ x: it, y: e.trace.mean_dist, color: hexA(variantColour(v, i), 0.55), width: 1.2, dash: [5, 3] });
      if (e.trace.n_candidates) corrLines.push({ x: it, y: e.trace.n_candidates, color: hexA(variantColour(v, i), 0.45), width: 1, dash: [4, 3] });
      if (e.err_t) {
        convLines.push({ x: Array.from({ length: e.err_t.length }, (_, j) => j), y: e.err_t.map((x) => Math.max(x, 1e-6)), color: variantColour(v, i), width: 1.8, dots: true });
        convLines.push({ x: Array.from({ length: e.err_r.length }, (_, j) => j), y: e.err_r.map((x) => Math.max(x * DEG, 1e-6)), color: hexA(variantColour(v, i), 0.55), width: 1.2, dash: [5, 3] });
      }
    });
    const cc = $("drill-corr");
    const cctx = cc.getContext("2d");
    plotRegion(cctx, { x: 0, y: 0, w: cc.width, h: cc.height }, { xmin: 0, xmax: itmax + 0.5, lines: corrLines, title: "valid (solid) and candidate (dashed) correspondences", xlabel: "iteration", empty: "no iteration ran: every variant stopped before the first" });
    cc.dataset.drawn = corrLines.length ? "1" : "0";
    const cv = $("drill-conv");
    const vctx = cv.getContext("2d");
    if (convLines.length) {
      plotRegion(vctx, { x: 0, y: 0, w: cv.width, h: cv.height }, { xmin: 0, xmax: itmax + 0.5, lines: convLines, log: true, title: "translation (m, solid) and rotation (°, dashed) error", xlabel: "iteration (0 = guess)", empty: "no iteration ran" });
    } else {
      vctx.fillStyle = "#fff"; vctx.fillRect(0, 0, cv.width, cv.height); vctx.fillStyle = "#555"; vctx.font = "13px sans-serif";
      vctx.fillText("No ground truth: no convergence reference for this pair.", 20, 40);
    }
    cv.dataset.drawn = "1";
    const cd = $("drill-dmax");
    plotRegion(cd.getContext("2d"), { x: 0, y: 0, w: cd.width, h: cd.height }, { xmin: 0, xmax: itmax + 0.5, lines: dmaxLines, log: true, title: "Dmax and mean distance (m)", xlabel: "iteration", empty: "no iteration ran" });
    cd.dataset.drawn = dmaxLines.length ? "1" : "0";
    legendInto(cc, variants);
    legendInto(cd, variants);
    // per-variant summary
    const t = $("drill-table"); t.innerHTML = "";
    t.append(el("tr", null, ["variant", "source", "reason", "iterations", "valid", "residual (m)", "error t (m)", "error θ (°)", "pose (dx m, dy m, dθ °)"].map((h) => el("th", { text: h }))));
    variants.forEach((v, i) => {
      const e = d.variants[v];
      t.append(el("tr", { "data-variant": v }, [
        el("td", null, [swatch(variantColour(v, i)), v]), el("td", { text: e.source || "–" }),
        el("td", { text: e.error ? e.error : (e.reason || "–") }), el("td", { class: "num", text: e.iterations === undefined ? "–" : e.iterations }),
        el("td", { class: "num", text: e.n_valid === undefined ? "–" : e.n_valid }), el("td", { class: "num", text: fixedU(e.residual, "m") }),
        el("td", { class: "num", text: fixedU(e.final_err_t, "m") }), el("td", { class: "num", text: e.final_err_r === undefined || e.final_err_r === null ? "–" : fixedU(e.final_err_r * DEG, "deg") }),
        el("td", { text: e.pose ? [fixedU(e.pose[0], "m"), fixedU(e.pose[1], "m"), fixedU(e.pose[2] * DEG, "deg")].join(", ") : "–" }),
      ]));
    });
  }
  function legendInto(canvas, variants) {
    const ctx = canvas.getContext("2d");
    ctx.font = "11px sans-serif";
    let y = 34;
    variants.forEach((v, i) => { ctx.fillStyle = variantColour(v, i); ctx.fillRect(canvas.width - 95, y - 8, 10, 10); ctx.fillStyle = "#333"; ctx.fillText(v, canvas.width - 80, y + 1); y += 14; });
  }
  function drawDrill() {
    const d = currentDrill;
    if (!d || !LX) return;
    for (const b of document.querySelectorAll("#drill-variants button")) b.classList.toggle("active", b.dataset.variant === currentVariant);
    $("drilldown").dataset.variant = currentVariant || "";
    const e = d.variants[currentVariant] || {};
    const model = scanLocal(d.k - 1), dataLocal = scanLocal(d.k);
    drawPair($("drill-before"), model, movePts(dataLocal, d.guess), e.corr_first, "before: guess, " + (currentVariant || "") + " first association");
    drawPair($("drill-after"), model, movePts(dataLocal, e.pose || d.guess), e.corr_final, "after: " + (currentVariant || "") + " final pose, " + (e.corr_final ? e.corr_final.shape[0] : 0) + " pairs");
  }

  // ------------------------------------------------------------------------------------------- timeline
  const state = { index: 0, playing: false, solution: null, incident: null };
  let TL = null;   // timeline map view and layers

  function buildTimeline() {
    const slider = $("timeline-slider");
    slider.max = Math.max(0, N - 1);
    const sel = $("timeline-solution");
    const mapNames = SOLUTIONS.filter((s) => LASER[s]);
    for (const s of mapNames) sel.append(el("option", { value: s, text: s }));
    // the timeline opens on the best solution's map (the first screen's first row)
    const best = D.reference && D.reference.best_solution;
    const firstVo = mapNames.find((s) => s.startsWith("vo-"));
    state.solution = (best && LASER[best] ? best : null) || firstVo || mapNames[0] || null;
    if (state.solution) sel.value = state.solution;
    sel.addEventListener("change", () => { state.solution = sel.value; TL.cumK = -1; render(); });
    slider.addEventListener("input", () => setIndex(+slider.value));
    $("timeline-play").addEventListener("click", togglePlay);
    const legend = $("timeline-legend");
    for (const s of SOLUTIONS) if (POSES[s]) legend.append(el("span", { class: "item" }, [swatch(colourOf(s)), s]));
    legend.append(el("span", { class: "item" }, [swatch("#e0218a"), "current scan (at the map solution's pose)"]));
    // pose table
    const pt = $("timeline-poses");
    pt.append(el("tr", null, ["solution", "x (m)", "y (m)", "θ (°)", "Δ to truth (m)", "match"].map((h) => el("th", { text: h }))));
    TL = { rows: {}, reasons: {} };
    for (const s of Object.keys(D.series || {})) if (D.series[s].reason) TL.reasons[s] = unpack(D.series[s].reason);
    for (const s of SOLUTIONS) if (POSES[s]) {
      const cells = [el("td", { class: "num" }), el("td", { class: "num" }), el("td", { class: "num" }), el("td", { class: "num" }), el("td")];
      pt.append(el("tr", { "data-solution": s }, [el("td", null, [swatch(colourOf(s)), s])].concat(cells)));
      TL.rows[s] = cells;
    }
    document.querySelector(".timeline-controls").append(focusSelect("timeline-focus"));
    // map layers: drawn once for the whole-run view, per frame when zoomed on the robot
    const canvas = $("timeline-map");
    TL.bounds = GT_BOUNDS || (REF ? worldPointsBounds(REF, 3) : { x0: -1, x1: 1, y0: -1, y1: 1 });
    const aspect = (TL.bounds.y1 - TL.bounds.y0) / Math.max(1e-6, TL.bounds.x1 - TL.bounds.x0);
    canvas.height = Math.round(Math.max(320, Math.min(640, canvas.width * aspect * 1.12)));
    TL.zoom = 1;
    TL.base = offscreen(canvas.width, canvas.height);
    TL.counts = new Uint16Array(canvas.width * canvas.height);
    TL.layer = offscreen(canvas.width, canvas.height);
    setTimelineView(makeView(TL.bounds, canvas.width, canvas.height, 0.05));
    $("timeline-zoom").addEventListener("change", (ev) => { TL.zoom = +ev.target.value || 1; if (TL.zoom === 1) setTimelineView(makeView(TL.bounds, canvas.width, canvas.height, 0.05)); render(); });
    // a strip of the run's singularities and events under the slider
    const strip = $("timeline-strip");
    const drawStrip = () => cachedCanvas(strip, (ctx) => {
      const W = strip.width, H = strip.height, L = 62, R = 10;
      const X = (t) => L + (t - TMIN) / Math.max(1e-9, TMAX - TMIN) * (W - L - R);
      ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
      ctx.fillStyle = "#f0f2f4"; ctx.fillRect(L, 0, W - L - R, H);
      for (const e of D.events || []) { ctx.fillStyle = "rgba(120,120,120,0.35)"; ctx.fillRect(X(e.t_start), 0, Math.max(2, X(e.t_end) - X(e.t_start)), 7); }
      for (const s of focusedSingularities()) {
        ctx.fillStyle = hexA(colourOf(s.solution), 0.35); ctx.fillRect(X(s.t_start), 9, Math.max(2, X(s.t_end) - X(s.t_start)), H - 9);
        ctx.fillStyle = colourOf(s.solution); ctx.fillRect(X(s.t_peak) - 1, 9, 2, H - 9);
      }
      ctx.fillStyle = "#555"; ctx.font = "11px sans-serif"; ctx.fillText("events", 4, 8); ctx.fillText("incidents", 4, 21);
      return { X, x0: L, x1: W - R, y0: 0, y1: H, xmin: TMIN, xmax: TMAX, toX: (px) => TMIN + (px - L) / (W - L - R) * (TMAX - TMIN) };
    });
    drawStrip();
    FOCUS.redraw.push(drawStrip);
    strip.addEventListener("click", (ev) => {
      const t = clickToTime(strip, ev);
      if (t === null) return;
      // a click near a singularity's peak chooses it; elsewhere it moves the timeline
      const rect = strip.getBoundingClientRect(), tol = 4 * (TMAX - TMIN) / Math.max(1, rect.width);
      const near = focusedSingularities().filter((s) => Math.abs(s.t_peak - t) <= tol).sort((a, b) => Math.abs(a.t_peak - t) - Math.abs(b.t_peak - t));
      if (near.length) selectMark(near[0].id); else setIndex(indexOfTime(t));
    });
    CURSOR_CANVASES.push(strip);
    // meta-data lanes
    buildSeries();
    canvas.addEventListener("click", () => canvas.focus());
  }

  function setTimelineView(view) {
    TL.view = view;
    const W = view.W, H = view.H;
    const bctx = TL.base.getContext("2d");
    bctx.fillStyle = "#fff"; bctx.fillRect(0, 0, W, H);
    drawWalls(bctx, view, "#b8c0c8", 2);
    if (REF && LX) {
      const counts = new Uint16Array(W * H);
      rasterize(counts, view, REF, 0, N - 1, TL.zoom > 1 ? 1 : 2);
      const off = offscreen(W, H);
      off.getContext("2d").putImageData(densityImage(bctx, counts, W, H, "#9aa3ad", 0.45), 0, 0);
      bctx.drawImage(off, 0, 0);
    }
    scaleBar(bctx, view);
    TL.cumK = -1;
  }

  function buildSeries() {
    const canvas = $("timeline-series");
    const vo = Object.keys(D.series || {});
    const cols = D.series_columns.filter((c) => vo.some((s) => D.series[s][c.key]));
    if (!vo.length || !cols.length) {
      const ctx = canvas.getContext("2d"); canvas.height = 60;
      ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height); ctx.fillStyle = "#555"; ctx.font = "13px sans-serif";
      ctx.fillText("No meta-data in this run (no scan-matching solution).", 20, 34);
      canvas.dataset.drawn = "1";
      return;
    }
    const laneH = 112;
    canvas.height = laneH * cols.length;
    const data = {};
    for (const s of vo) { data[s] = {}; for (const c of cols) if (D.series[s][c.key]) data[s][c.key] = unpack(D.series[s][c.key]); }
    const draw = () => {
      const bands = (D.events || []).map((e) => ({ x0: e.t_start, x1: Math.max(e.t_end, e.t_start + 0.1), color: "rgba(120,120,120,0.16)" })).concat(singularityBands());
      const markers = singularityMarkers();
      const order = vo.filter((s) => s !== FOCUS.name).concat(vo.filter((s) => s === FOCUS.name));
      cachedCanvas(canvas, (ctx) => cols.map((c, i) => plotRegion(ctx, { x: 0, y: i * laneH, w: canvas.width, h: laneH }, {
        xmin: TMIN, xmax: TMAX, log: c.log, title: c.label, xlabel: i === cols.length - 1 ? "time (s)" : null,
        lines: order.filter((s) => data[s][c.key]).map((s) => Object.assign({ x: T, y: data[s][c.key] }, lineStyle(s, 1))),
        bands, markers,
      })));
      if (N) drawCursor(canvas, T[state.index]);
    };
    draw();
    FOCUS.redraw.push(draw);
    canvas.addEventListener("click", (ev) => { const t = clickToTime(canvas, ev); if (t !== null) setIndex(indexOfTime(t)); });
    CURSOR_CANVASES.push(canvas);
  }

  function poseAt(name, k) {
    const p = POSES[name];
    if (!p || !isFinite(p[3 * k])) return null;
    return [p[3 * k], p[3 * k + 1], p[3 * k + 2]];
  }

  function render() {
    if (!TL) return;
    const k = state.index;
    const canvas = $("timeline-map");
    const ctx = canvas.getContext("2d");
    const W = canvas.width, H = canvas.height;
    if (TL.zoom > 1) {   // follow the robot: a window 1/zoom of the whole run's, centred on it
      const c = (GT && poseAt(GT, k)) || (state.solution && poseAt(state.solution, k)) || [0.5 * (TL.bounds.x0 + TL.bounds.x1), 0.5 * (TL.bounds.y0 + TL.bounds.y1)];
      const hw = 0.5 * (TL.bounds.x1 - TL.bounds.x0) / TL.zoom, hh = 0.5 * (TL.bounds.y1 - TL.bounds.y0) / TL.zoom;
      setTimelineView(makeView({ x0: c[0] - hw, x1: c[0] + hw, y0: c[1] - hh, y1: c[1] + hh }, W, H, 0.05));
    }
    const view = TL.view;
    ctx.drawImage(TL.base, 0, 0);
    // the cumulative map built so far by the chosen solution
    if (state.solution && LX) {
      if (TL.cumK < 0 || k < TL.cumK || TL.cumSolution !== state.solution) {
        TL.counts.fill(0); TL.cumK = -1; TL.cumSolution = state.solution;
      }
      if (k > TL.cumK) rasterize(TL.counts, view, state.solution, TL.cumK + 1, k, 1);
      TL.cumK = k;
      TL.layer.getContext("2d").putImageData(densityImage(ctx, TL.counts, W, H, "#1d2228", 0.9), 0, 0);
      ctx.drawImage(TL.layer, 0, 0);
    }
    for (const s of SOLUTIONS) if (POSES[s]) drawPath(ctx, view, s, k, hexA(colourOf(s), s === GT ? 0.8 : 0.7), s === GT ? 2 : 1.4);
    // the current scan at the chosen solution's laser pose
    const lp = state.solution ? LASER[state.solution] : null;
    if (lp && LX && isFinite(lp[3 * k])) {
      const x = lp[3 * k], y = lp[3 * k + 1], th = lp[3 * k + 2], c = Math.cos(th), s = Math.sin(th);
      ctx.fillStyle = "#e0218a";
      for (let j = 0; j < B; j++) {
        const i = k * B + j; if (LX[i] !== LX[i]) continue;
        ctx.fillRect(view.px(x + c * LX[i] - s * LY[i]) - 1.5, view.py(y + s * LX[i] + c * LY[i]) - 1.5, 3, 3);
      }
    }
    let robot = null;
    for (const s of SOLUTIONS) {
      if (s === GT) continue;
      const p = poseAt(s, k); if (p) drawRobot(ctx, view, p, colourOf(s), 8);
    }
    if (GT) { const p = poseAt(GT, k); if (p) { drawRobot(ctx, view, p, colourOf(GT), 11); robot = p; } }
    if (!robot && REF) robot = poseAt(REF, k);
    // readout and test hooks
    const t = N ? T[k] : 0;
    canvas.dataset.index = k; canvas.dataset.t = t.toFixed(3);
    if (robot) { canvas.dataset.robotX = view.px(robot[0]).toFixed(1); canvas.dataset.robotY = view.py(robot[1]).toFixed(1); }
    const sing = (D.incidents || []).filter((s) => t >= s.t_start - 0.05 && t <= s.t_end + 0.05);
    const ev = (D.events || []).filter((e) => t >= e.t_start - 0.05 && t <= e.t_end + 0.05);
    $("timeline-readout").textContent = "t = " + fmtU(t, "s") + " · scan " + k + " / " + Math.max(0, N - 1) +
      (robot ? " · robot at (" + fixedU(robot[0], "m") + ", " + fixedU(robot[1], "m") + ") m, " + fmtU(robot[2] * 180 / Math.PI, "deg") : "") +
      (sing.length ? " · incident: " + sing.map((s) => s.id + " " + s.cause).join(", ") : "") +
      (ev.length ? " · testbed: " + ev.map((e) => e.kind).join(", ") : "");
    const gt = GT ? poseAt(GT, k) : null;
    for (const s of Object.keys(TL.rows)) {
      const p = poseAt(s, k), cells = TL.rows[s];
      cells[0].textContent = p ? fixedU(p[0], "m") : "–"; cells[1].textContent = p ? fixedU(p[1], "m") : "–";
      cells[2].textContent = p ? fixedU(wrap(p[2]) * 180 / Math.PI, "deg") : "–";
      cells[3].textContent = p && gt ? fixedU(Math.hypot(p[0] - gt[0], p[1] - gt[1]), "m") : "–";
      const rc = TL.reasons[s] ? TL.reasons[s][k] : 0;
      cells[4].textContent = rc ? D.reasons[rc] : "";
      cells[4].className = rc > 1 ? "level-high" : "";
    }
    for (const c of CURSOR_CANVASES) drawCursor(c, t);
    canvas.dataset.drawn = "1";
  }

  function setIndex(k) {
    if (!N) return;
    k = Math.max(0, Math.min(N - 1, Math.round(k)));
    state.index = k;
    const slider = $("timeline-slider");
    if (+slider.value !== k) slider.value = k;
    document.body.dataset.index = k;
    render();
  }

  let playHandle = null, playLast = 0, playAcc = 0;
  function togglePlay() {
    state.playing = !state.playing;
    const btn = $("timeline-play");
    btn.innerHTML = state.playing ? "&#10074;&#10074; pause" : "&#9654; play";
    btn.dataset.playing = state.playing ? "1" : "0";
    if (state.playing) {
      if (state.index >= N - 1) setIndex(0);
      playLast = performance.now(); playAcc = 0;
      const step = (now) => {
        if (!state.playing) return;
        playAcc += (now - playLast) / 1000 * SCAN_RATE * (+$("timeline-speed").value || 1);
        playLast = now;
        if (playAcc >= 1) { const n = Math.floor(playAcc); playAcc -= n; setIndex(state.index + n); }
        if (state.index >= N - 1) { togglePlay(); return; }
        playHandle = requestAnimationFrame(step);
      };
      playHandle = requestAnimationFrame(step);
    } else if (playHandle) { cancelAnimationFrame(playHandle); playHandle = null; }
  }

  document.addEventListener("keydown", (ev) => {
    const tag = ev.target && ev.target.tagName;
    if (tag === "SELECT" || tag === "TEXTAREA" || (tag === "INPUT" && ev.target.type !== "range")) return;
    if (ev.key === "ArrowRight" || ev.key === "ArrowLeft") {
      const d = (ev.key === "ArrowRight" ? 1 : -1) * (ev.shiftKey ? 10 : 1);
      ev.preventDefault();
      setIndex(state.index + d);
    } else if (ev.key === " " && tag !== "BUTTON") {
      ev.preventDefault(); togglePlay();
    }
  });

  function buildFigures() {
    const g = $("figures-gallery");
    const figs = D.figures || [];
    $("figures-note").textContent = figs.length ? figs.length + " figures from RUN/figures." : "No figures in RUN/figures (run `navscope report` after the figures are made, or see the canvases above).";
    for (const f of figs) {
      if (f.src) {
        const fig = el("figure", { "data-png": f.name }, [el("img", { src: f.src, alt: f.name, "data-figure": "png-" + f.name }), el("figcaption", { text: f.file + " (click to enlarge)" })]);
        fig.addEventListener("click", () => fig.classList.toggle("wide"));
        g.append(fig);
      }
      else g.append(el("figure", { "data-png": f.name }, [el("figcaption", null, [el("a", { href: f.file, text: f.file }),
        " (" + Math.round(f.bytes / 1024) + " kB, not embedded to keep the page light; it is beside this page in the run directory)"])]));
    }
  }

  function buildModel() {
    const M = D.model;
    if (!M) return;
    $("section-model").hidden = false;
    $("toc-model").hidden = false;
    const v = M.verdicts || {};
    $("model-note").textContent = "RUN/model/comparison.json (navscope compare-model): this run's log against the real log " + M.real +
      " (its truth: " + M.truth + "). Each statistic's distance (KS D for a distribution, a log ratio or a difference for a figure) against the same distance between the real log's two halves; agrees within 1.5 times it. " +
      Object.keys(v).sort().map((k) => v[k] + " " + k).join(", ") + ".";
    const num = (x, d) => (x === null || x === undefined) ? "-" : (Math.abs(x) >= 1000 || (Math.abs(x) < 0.01 && x !== 0) ? x.toExponential(2) : x.toFixed(d));
    const t = $("model-table");
    t.append(el("tr", null, ["statistic", "unit", "real", "simulated", "distance", "real vs real", "verdict"].map((h) => el("th", { text: h }))));
    for (const r of M.rows || []) {
      const verdict = r.verdict === "off" && r.factor ? "off x" + r.factor.toFixed(1) : r.verdict;
      t.append(el("tr", { "data-verdict": r.verdict }, [el("td", { text: r.label }), el("td", { text: r.unit || "" }), el("td", { text: num(r.real, 3) }),
        el("td", { text: num(r.simulated, 3) }), el("td", { text: r.distance === null ? "-" : r.distance_kind + " " + num(r.distance, 3) }),
        el("td", { text: num(r.spread, 3) }), el("td", { text: verdict })]));
    }
    const vo = (M.vo && M.vo.rows) || [];
    if (vo.length) {
      const tv = $("model-vo");
      tv.append(el("tr", null, ["VO solution, real / simulated", "p50 mm", "p90 mm", "p50 deg", "p90 deg", "abnormal %", "verdict"].map((h) => el("th", { text: h }))));
      for (const r of vo) {
        tv.append(el("tr", { "data-verdict": r.verdict }, [el("td", { text: r.name }), el("td", { text: num(r.real_p50_mm, 2) + " / " + num(r.sim_p50_mm, 2) }),
          el("td", { text: num(r.real_p90_mm, 2) + " / " + num(r.sim_p90_mm, 2) }), el("td", { text: num(r.real_p50_deg, 3) + " / " + num(r.sim_p50_deg, 3) }),
          el("td", { text: num(r.real_p90_deg, 3) + " / " + num(r.sim_p90_deg, 3) }), el("td", { text: num(100 * r.real_abnormal, 1) + " / " + num(100 * r.sim_abnormal, 1) }),
          el("td", { text: r.verdict })]));
      }
      $("model-ranking").textContent = "Ranked by p50 (best first): real " + M.vo.ranking_real.join(", ") + "; simulated " + M.vo.ranking_sim.join(", ") +
        (M.vo.ranking_same ? " (the same)." : " (not the same).");
    }
  }

  // ------------------------------------------------------------------------------------------- score
  // the singularity score of `navscope singularities --score`: what the reference is, what "abnormal" means, the
  // chance precision, then per detector and solution; "–" where a figure has no meaning
  function buildScore() {
    const sc = D.singularity_score;
    if (!sc || !sc.detectors) return;
    $("incident-score").hidden = false;
    const scans = sc.reference === "scans";
    const tol = sc.tolerance || {};
    const parts = [sc.reference_headline, sc.abnormal ? "Abnormal: " + sc.abnormal : null, sc.chance ? sc.chance[0].toUpperCase() + sc.chance.slice(1) : null,
      "Tolerance -" + (tol.before_s || 0) + " / +" + (tol.after_s || 0) + " s around each window; latency is the median onset delay in seconds.",
      sc.reference === "event log" ? "Cause accuracy: the share of the events found whose detection names an accepted cause." : "Cause accuracy: – (this reference names no causes)."];
    $("score-note").textContent = parts.filter((p) => p).map((p) => p.replace(/\.?$/, ".")).join(" ");
    const f = (v) => (v === null || v === undefined || typeof v !== "number" || !isFinite(v) ? "–" : v.toFixed(2));
    const head = ["detector", "solution"].concat(scans ? ["judged by"] : [], ["precision", "chance", "recall"], scans ? ["gross recall"] : [],
      ["median latency (s)", "cause accuracy", "detections", scans ? "abnormal spans" : "expected events"]);
    const t = $("score-table");
    t.append(el("tr", null, head.map((h) => el("th", { text: h }))));
    for (const det in sc.detectors) {
      const d = sc.detectors[det];
      const rows = Object.entries(d.solutions || {}).concat([["(all)", d.overall || {}]]);
      for (const [sol, r] of rows) {
        const nRef = scans ? r.spans : r.expected_events;
        if (!scans && sol !== "(all)" && !r.detections && !nRef) continue;
        const cells = [det, sol].concat(scans ? [sol === "(all)" ? "–" : (r.judged_by_matcher || "–")] : [],
          [f(r.precision), f(r.chance_precision), f(r.recall)], scans ? [f(r.gross_recall)] : [],
          [f(r.latency_median_s), f(r.cause_accuracy), String(r.detections || 0), String(nRef || 0)]);
        t.append(el("tr", { "data-detector": det, "data-solution": sol }, cells.map((c, i) => el("td", { class: i < (scans ? 3 : 2) ? "" : "num", text: c }))));
      }
    }
  }

  // ------------------------------------------------------------------------------------------- start
  guarded("header", buildHeader);
  guarded("summary", buildSummary);
  guarded("dataset", buildDataset);
  guarded("events", buildEvents);
  guarded("metrics", buildMetrics);
  guarded("maps", buildMaps);
  guarded("errors", buildErrors);
  guarded("timeline", buildTimeline);
  guarded("incidents", buildIncidents);
  guarded("score", buildScore);
  guarded("figures", buildFigures);
  guarded("model", buildModel);
  guarded("timeline", () => setIndex(0));
  window.navscopeReport = { setIndex, selectIncident, state, indexOfTime, times: T };
  const ms = performance.now() - T_START;
  document.body.dataset.scriptMs = ms.toFixed(1);
  document.body.dataset.ready = "1";
})();
