// dgf-mav view: the swarm top-down in the mission frame, live (WebSocket) or from a record (replay).
// No framework and no CDN: the page must work on an offline field laptop.
// window.dgfView is the page's state, readable by scripts and browser tests.
"use strict";

const STATE_COLOURS = ["#8c8c8c", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"]; // flock S1 S2 S3 S4
const HOLE_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#d62728"];
const STATE_NAMES = ["flock", "S1", "S2", "S3 pass", "S4 wait"];
const TRAIL_POINTS = 16;
const TRAIL_STEP_S = 0.5;

const params = new URLSearchParams(location.search);
const token = params.get("token");
const $ = (id) => document.getElementById(id);

const view = window.dgfView = {
  mode: null, info: null, scene: null, state: null, connected: false, ended: false, endMetrics: null,
  frames: 0, connects: 0, events: [], trails: [], lastTrailT: -1e9, bounds: null, transform: null,
  commandResults: [], replayT: 0, playing: false, speed: 1,
  colourOf(state) { return STATE_COLOURS[Math.max(0, Math.min(4, state | 0))]; },
  toScreen(q) { const tr = view.transform; return tr ? [tr.x0 + (q[1] - tr.e0) * tr.s, tr.y0 - (q[0] - tr.n0) * tr.s] : null; },
};

function headers(extra) {
  const h = Object.assign({}, extra || {});
  if (token) h["X-DGF-Token"] = token;
  return h;
}

async function getJSON(path) {
  const r = await fetch(path, { headers: headers(), cache: "no-store" });
  if (!r.ok) throw new Error(`${path}: HTTP ${r.status}`);
  return r.json();
}

// ---- drawing -------------------------------------------------------------------------------
const canvas = $("map");
const ctx = canvas.getContext("2d");

function growBounds(points) {
  let b = view.bounds;
  for (const p of points) {
    if (!p || p[0] == null || p[1] == null || !isFinite(p[0]) || !isFinite(p[1])) continue;
    if (!b) b = view.bounds = { n0: p[0], n1: p[0], e0: p[1], e1: p[1] };
    b.n0 = Math.min(b.n0, p[0]); b.n1 = Math.max(b.n1, p[0]);
    b.e0 = Math.min(b.e0, p[1]); b.e1 = Math.max(b.e1, p[1]);
  }
}

function fit() {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  const b = view.bounds || { n0: -10, n1: 10, e0: -10, e1: 10 };
  const m = 8;
  const spanN = b.n1 - b.n0 + 2 * m, spanE = b.e1 - b.e0 + 2 * m;
  const s = Math.min(w / spanE, h / spanN);
  const cx = (b.e0 + b.e1) / 2, cn = (b.n0 + b.n1) / 2;
  view.transform = { s, e0: cx, n0: cn, x0: w / 2, y0: h / 2 };
  return { w, h, s };
}

function line(a, b) { const p = view.toScreen(a), q = view.toScreen(b); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); }

function draw() {
  const { w, h, s } = fit();
  ctx.clearRect(0, 0, w, h);
  const sc = view.scene;
  if (!sc) return;
  // geofence
  if (sc.fence && sc.fence.length > 2) {
    ctx.beginPath();
    sc.fence.forEach((p, i) => { const x = view.toScreen(p); i ? ctx.lineTo(x[0], x[1]) : ctx.moveTo(x[0], x[1]); });
    ctx.closePath(); ctx.setLineDash([6, 4]); ctx.strokeStyle = "#c44"; ctx.lineWidth = 1; ctx.stroke(); ctx.setLineDash([]);
  }
  // walls (solid parts) and holes
  ctx.strokeStyle = "#111"; ctx.lineWidth = Math.max(3, Math.min(8, 0.35 * s)); ctx.lineCap = "butt";
  ctx.beginPath(); for (const wall of sc.walls) for (const seg of wall.solid) line(seg[0], seg[1]); ctx.stroke();
  const frame = view.state;
  const passage = (frame && frame.passage) || {};
  sc.holes.forEach((hole, k) => {
    const c = hole.center, t = hole.tangent, half = hole.width / 2;
    const a = [c[0] - t[0] * half, c[1] - t[1] * half], b = [c[0] + t[0] * half, c[1] + t[1] * half];
    const held = passage[hole.name] && passage[hole.name].holder.length > 0;
    ctx.strokeStyle = held ? "#2ca02c" : HOLE_COLOURS[k % HOLE_COLOURS.length];
    ctx.lineWidth = held ? 4 : 2; ctx.beginPath(); line(a, b); ctx.stroke();
    const p = view.toScreen(c), info = passage[hole.name];
    const lines = [hole.name];
    if (info) lines.push(`passing ${info.holder.length ? info.holder.join(",") : "–"} · queue ${info.queue.length} · through ${info.passed}`);
    ctx.font = "11px system-ui"; ctx.textAlign = "center";
    const w = Math.max(...lines.map((l) => ctx.measureText(l).width)) + 8;
    ctx.fillStyle = "rgba(255,255,255,.8)"; ctx.fillRect(p[0] - w / 2, p[1] - 14 - 13 * lines.length, w, 13 * lines.length + 4);
    lines.forEach((l, i) => { ctx.fillStyle = i ? "#222" : HOLE_COLOURS[k % HOLE_COLOURS.length]; ctx.font = i ? "11px system-ui" : "bold 12px system-ui";
      ctx.fillText(l, p[0], p[1] - 14 - 13 * (lines.length - 1 - i)); });
    ctx.textAlign = "start";
  });
  for (const tg of sc.targets) {
    const p = view.toScreen(tg.at), k = sc.hole_names.indexOf(tg.name);
    ctx.fillStyle = HOLE_COLOURS[(k < 0 ? 0 : k) % HOLE_COLOURS.length];
    star(p[0], p[1], 8); ctx.fillStyle = "#333"; ctx.font = "11px system-ui"; ctx.fillText(`target ${tg.name}`, p[0] + 9, p[1] + 4);
  }
  if (!frame) return;
  // trails
  ctx.lineWidth = 1.2;
  view.trails.forEach((tr, i) => {
    const v = frame.vehicles[i]; if (!v || tr.length < 2) return;
    const k = sc.hole_names.indexOf(v.hole);
    ctx.strokeStyle = k < 0 ? "rgba(120,120,120,.5)" : HOLE_COLOURS[k % HOLE_COLOURS.length] + "88";
    ctx.beginPath(); let started = false;
    for (const p of [...tr, v.q]) { if (!p || p[0] == null) continue; const x = view.toScreen(p); started ? ctx.lineTo(x[0], x[1]) : ctx.moveTo(x[0], x[1]); started = true; }
    ctx.stroke();
  });
  // vehicles: velocity arrow (1 s ahead), disc coloured by motion state, id
  const r = Math.max(5, Math.min(12, (sc.vehicle_width / 2) * s));
  for (const v of frame.vehicles) {
    if (!v.q || v.q[0] == null) continue;
    const p = view.toScreen(v.q);
    if (v.p && v.p[0] != null) {
      const tip = view.toScreen([v.q[0] + v.p[0], v.q[1] + v.p[1]]);
      const dx = tip[0] - p[0], dy = tip[1] - p[1], len = Math.hypot(dx, dy);
      if (len > r + 2) {
        ctx.strokeStyle = "#333"; ctx.lineWidth = 1.2; ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(tip[0], tip[1]);
        const ux = dx / len, uy = dy / len;
        ctx.lineTo(tip[0] - 6 * ux + 3.5 * uy, tip[1] - 6 * uy - 3.5 * ux); ctx.moveTo(tip[0], tip[1]);
        ctx.lineTo(tip[0] - 6 * ux - 3.5 * uy, tip[1] - 6 * uy + 3.5 * ux); ctx.stroke();
      }
    }
    ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
    if (v.active === false) {
      ctx.fillStyle = "#fff"; ctx.fill(); ctx.strokeStyle = "#b33"; ctx.lineWidth = 2; ctx.stroke();
      ctx.beginPath(); ctx.moveTo(p[0] - r * .6, p[1] - r * .6); ctx.lineTo(p[0] + r * .6, p[1] + r * .6);
      ctx.moveTo(p[0] + r * .6, p[1] - r * .6); ctx.lineTo(p[0] - r * .6, p[1] + r * .6); ctx.stroke();
    } else {
      ctx.fillStyle = view.colourOf(v.state); ctx.fill(); ctx.strokeStyle = "#000"; ctx.lineWidth = 0.6; ctx.stroke();
    }
    ctx.fillStyle = "#000"; ctx.font = "10px system-ui"; ctx.fillText(String(v.id), p[0] + r + 1, p[1] + r + 1);
  }
}

function star(x, y, r) {
  ctx.beginPath();
  for (let i = 0; i < 10; i++) { const a = -Math.PI / 2 + i * Math.PI / 5, rr = i % 2 ? r * .45 : r; ctx.lineTo(x + rr * Math.cos(a), y + rr * Math.sin(a)); }
  ctx.closePath(); ctx.fill(); ctx.strokeStyle = "#000"; ctx.lineWidth = .6; ctx.stroke();
}

// ---- side panels ---------------------------------------------------------------------------
function fmt(x, d) { return x == null || !isFinite(x) ? "–" : Number(x).toFixed(d); }
function esc(s) { return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]); }

function panels() {
  const f = view.state;
  if (!f) return;
  $("phase").textContent = "phase " + (view.ended ? "ended" : f.phase) + (f.paused ? " (paused)" : "");
  $("clock").textContent = "t = " + fmt(f.t, 1) + " s";
  const passed = f.vehicles.filter((v) => v.passed).length;
  $("passed").textContent = `passed ${passed}/${f.n}`;
  const rows = [];
  for (const name of (view.scene ? view.scene.hole_names : [])) {
    const p = (f.passage || {})[name] || { holder: [], queue: [], passed: 0 };
    rows.push(`<tr><td>${esc(name)}</td><td>${p.holder.length ? p.holder.join(", ") : "–"}</td><td>${p.queue.length ? p.queue.join(", ") : "–"}</td><td>${p.passed}</td></tr>`);
  }
  $("holes").tBodies[0].innerHTML = rows.join("");
  const lp = f.loop;
  $("loop").innerHTML = lp ? [["rate", fmt(lp.rate_hz, 0) + " Hz"], ["cycle p99", fmt(lp.p99_ms, 2) + " ms"],
    ["telemetry age", fmt(lp.age_ms, 0) + " ms"], ["overruns", lp.overruns == null ? "–" : lp.overruns]]
    .map(([k, v]) => `<span>${k} <b>${v}</b></span>`).join("") : "<span>not in this record</span>";
  const vr = f.vehicles.map((v) => {
    const link = v.excluded ? "excluded" + (typeof v.excluded === "string" ? ": " + esc(v.excluded) : "") : (v.active === false ? "stale" : "ok");
    return `<tr class="${v.active === false ? "out" : ""}"><td>${v.id}</td><td><span class="dot" style="background:${view.colourOf(v.state)}"></span>${STATE_NAMES[v.state] || v.state}</td>` +
      `<td>${v.hole == null ? "–" : esc(v.hole)}</td><td>${fmt(v.age_ms, 0)}</td><td>${v.loss == null ? "–" : fmt(100 * v.loss, 1) + "%"}</td><td>${link}</td></tr>`;
  });
  $("vehicles").tBodies[0].innerHTML = vr.join("");
}

function describe(e) {
  const skip = new Set(["t", "kind", "seq", "mission", "flight_t", "metrics"]);
  return Object.entries(e).filter(([k]) => !skip.has(k)).map(([k, v]) => `${k}=${typeof v === "object" ? JSON.stringify(v) : v}`).join(" ");
}
const WARN = new Set(["stale", "failsafe", "abort", "stall", "geofence_breach", "separation_hold", "command_rejected", "bad_command", "hold_failed"]);

function renderEvents() {
  const list = view.events.slice(-200).reverse();
  $("events").innerHTML = list.map((e) => `<li class="${WARN.has(e.kind) ? "warn" : ""}">[${fmt(e.t, 1)}] ${esc(e.kind)} ${esc(describe(e))}</li>`).join("");
}

function addEvents(events) {
  for (const e of events) {
    view.events.push(e);
    if (e.kind === "end") { view.ended = true; view.endMetrics = e.metrics || null; showEnd(); }
    if (e.kind === "envelope" && e.fence && view.scene) view.scene.fence = e.fence;
  }
  if (view.events.length > 1000) view.events.splice(0, view.events.length - 1000);
  if (events.length) renderEvents();
}

function showEnd() {
  const m = view.endMetrics || {};
  const b = $("banner");
  b.hidden = false;
  b.textContent = `flight ended: ${m.success ? "SUCCESS" : "not successful"}` + (m.passed != null ? `, ${m.passed}/${m.n} through` : "") +
    (m.aborted ? `, aborted (${m.aborted})` : "") + (m.passage_time_s != null ? `, passage ${fmt(m.passage_time_s, 1)} s` : "");
  $("ops").hidden = true;
}

function setFrame(frame) {
  view.state = frame; view.frames += 1;
  growBounds(frame.vehicles.map((v) => v.q));
  if (view.mode === "live" && frame.t - view.lastTrailT >= TRAIL_STEP_S || frame.t < view.lastTrailT) {
    if (frame.t < view.lastTrailT) view.trails = [];
    view.lastTrailT = frame.t;
    frame.vehicles.forEach((v, i) => { (view.trails[i] = view.trails[i] || []).push(v.q); if (view.trails[i].length > TRAIL_POINTS) view.trails[i].shift(); });
  }
  if (frame.trail) view.trails = frame.trail;
  if (frame.ended && !view.ended) { view.ended = true; }
  render();
}

// Drawing costs the machine the page runs on (often the ground station itself): a hidden tab
// draws nothing, and the tables refresh at most 4 times a second; the map follows every frame.
let lastPanels = 0;
function render() {
  if (document.hidden) return;
  const now = performance.now();
  if (now - lastPanels >= 250 || view.mode === "replay") { lastPanels = now; panels(); }
  draw();
}
document.addEventListener("visibilitychange", render);

function setScene(scene) {
  view.scene = scene;
  $("mission").textContent = scene.mission;
  growBounds([...scene.holes.map((h) => h.center), ...scene.targets.map((t) => t.at)]);
  $("legend").innerHTML = STATE_NAMES.map((n, i) => `<i style="background:${STATE_COLOURS[i]}"></i>${n}`).join("") + `<i style="background:#fff;border:2px solid #b33"></i>stale/excluded`;
}

// ---- live ----------------------------------------------------------------------------------
let socket = null, retry = 500;

function connect() {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : "");
  const ws = socket = new WebSocket(url);
  ws.onopen = () => { retry = 500; };
  ws.onmessage = (msg) => {
    let data; try { data = JSON.parse(msg.data); } catch (e) { return; }
    if (data.type === "hello") {
      view.connected = true; view.connects += 1; setConn(true);
      setScene(data.scene);
      view.trails = (data.trail || []).map((t) => t.slice(-TRAIL_POINTS));
      if (data.ended) view.ended = true;
    } else if (data.type === "frame") {
      addEvents(data.events || []);
      if (data.frame) setFrame(data.frame);
      view.stats = data.stats;
    }
  };
  ws.onclose = () => {
    view.connected = false; setConn(false);
    if (socket === ws && !view.closedByPage) setTimeout(connect, retry);
    retry = Math.min(retry * 2, 4000);
  };
}
view.disconnect = () => { view.closedByPage = true; if (socket) socket.close(); };
view.reconnect = () => { view.closedByPage = false; connect(); };

function setConn(on) {
  const c = $("conn");
  c.textContent = on ? "live" : (view.ended ? "flight over" : "reconnecting…");
  c.className = "badge " + (on ? "conn-on" : "conn-off");
}

async function command(name) {
  const key = view.info && view.info.command_key;
  try {
    const r = await fetch("/api/command", { method: "POST", headers: headers({ "X-DGF-Key": key || "", "Content-Type": "text/plain" }), body: name });
    const body = await r.json().catch(() => ({}));
    view.commandResults.push({ cmd: name, status: r.status });
    $("cmd-result").textContent = r.ok ? `${name}: sent` : `${name}: refused (${body.error || r.status})`;
  } catch (e) {
    view.commandResults.push({ cmd: name, status: 0 });
    $("cmd-result").textContent = `${name}: failed (${e.message})`;
  }
}
view.command = command;

function wireButtons() {
  for (const b of document.querySelectorAll("#ops button")) {
    b.addEventListener("click", () => {
      if (b.dataset.confirm && !b.classList.contains("armed")) {
        b.classList.add("armed"); b.textContent = `confirm ${b.dataset.cmd}`;
        setTimeout(() => { b.classList.remove("armed"); b.textContent = b.dataset.cmd; }, 4000);
        return;
      }
      b.classList.remove("armed"); b.textContent = b.dataset.cmd;
      command(b.dataset.cmd);
    });
  }
}

// ---- replay --------------------------------------------------------------------------------
let fetching = false, pendingT = null;

async function loadFrame(t) {
  if (fetching) { pendingT = t; return; } // newest wins: one request in flight
  fetching = true;
  try {
    const frame = await getJSON(`/api/frame?t=${t}&trail=${TRAIL_POINTS * TRAIL_STEP_S}`);
    setFrame(frame);
    view.events = view.allEvents.filter((e) => e.t <= frame.t + 1e-9);
    renderEvents();
    $("replay-t").textContent = `${fmt(frame.t, 1)} / ${fmt(view.info.t1, 1)} s`;
  } finally {
    fetching = false;
    if (pendingT !== null) { const next = pendingT; pendingT = null; loadFrame(next); }
  }
}
view.seek = (t) => { view.replayT = Math.max(view.info.t0, Math.min(view.info.t1, t)); $("slider").value = view.replayT; return loadFrame(view.replayT); };
view.play = () => { view.playing = true; $("play").textContent = "pause"; };
view.pause = () => { view.playing = false; $("play").textContent = "play"; };

async function startReplay(info) {
  $("replay").hidden = false;
  const sl = $("slider");
  sl.min = info.t0; sl.max = info.t1; sl.step = Math.max(0.05, (info.t1 - info.t0) / 2000);
  $("partial").textContent = info.partial ? "partial record (the run did not close cleanly)" : "";
  view.allEvents = await getJSON("/api/events");
  if (info.metrics) { view.endMetrics = info.metrics; }
  sl.addEventListener("input", () => { view.pause(); view.seek(parseFloat(sl.value)); });
  $("play").addEventListener("click", () => { if (view.playing) view.pause(); else { if (view.replayT >= info.t1) view.replayT = info.t0; view.play(); } });
  $("speed").addEventListener("change", () => { view.speed = parseFloat($("speed").value); });
  let last = performance.now();
  setInterval(() => {
    const now = performance.now(), dt = (now - last) / 1000; last = now;
    if (!view.playing) return;
    view.replayT = Math.min(info.t1, view.replayT + dt * view.speed);
    $("slider").value = view.replayT;
    loadFrame(view.replayT);
    if (view.replayT >= info.t1) view.pause();
  }, 100);
  await view.seek(info.t0);
}

// ---- start ---------------------------------------------------------------------------------
async function main() {
  let info;
  try { info = view.info = await getJSON("/api/info"); } catch (e) { $("conn").textContent = "not authorised or server gone: " + e.message; return; }
  view.mode = info.mode;
  $("mode").textContent = info.mode === "live" ? "live" : "replay";
  if (info.mode === "live") {
    if (!info.readonly) { $("ops").hidden = false; wireButtons(); }
    connect();
  } else {
    setConn(true); $("conn").textContent = info.record.split("/").slice(-1)[0];
    setScene(await getJSON("/api/scene"));
    await startReplay(info);
  }
  window.addEventListener("resize", draw);
}
main();
