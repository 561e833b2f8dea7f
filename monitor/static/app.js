// fleet dashboard: one WebSocket, frames at display rate, commands back to the world.
"use strict";
const ACTIONS = ["KeepGoing", "TurnLeft", "TurnRight", "Wait"];
const SHORT = ["K", "L", "R", "W"];
const state = { obstacles: null, world: null, trails: {}, chart: [], reports: {}, alive: [], status: {},
                selected: null, qtable: null, approach: "", states: 0,
                bags: [],      // a scenario's [sim s, bags delivered so far], one per frame
                heat: null };  // where carts collided and waited: counts per 20 px cell, per frame
const HEAT_CELL = 20, BAGS_WINDOW_S = 60;
const JAM_STUCK = "#d97706", JAM_DEAD = "#8250df";  // a stuck cart's outline, a deadlocked one's
window.fleet = { frames: 0, agents: 0, obstacles: 0, chartPoints: 0, lastReply: null, positions: [] };
const $ = (id) => document.getElementById(id);
// The per-run token is in this page's address (?token=...); every request of the page carries it.
// Nothing the fleet sends is ever put into the page as HTML: only as text (no innerHTML).
const TOKEN = new URLSearchParams(location.search).get("token") || "";
let ws, readOnly = false, replay = false, seeking = false;
const REPLAY_WHY = "a replay of a recorded run: its world cannot be changed";

function el(tag, text, cls) {
  const e = document.createElement(tag);
  if (text !== undefined && text !== null) e.textContent = String(text);
  if (cls) e.className = cls;
  return e;
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(TOKEN)}`);
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "frame") onFrame(m);
    else if (m.type === "hello") {
      setReadOnly(!!m.read_only, "this dashboard is read-only: it takes no commands");
      if (m.mode === "replay") setReplay();
    }
    else if (m.type === "reply") onReply(m);
    else if (m.type === "qtable") { if (m.id === state.selected) { state.qtable = m.table; drawHeat(); } }
  };
  ws.onclose = () => setTimeout(connect, 1000);  // the monitor restarted or the run ended
}

function setReadOnly(ro, why) {
  readOnly = ro;
  for (const id of ["pause", "resize", "w", "h"]) { $(id).disabled = ro; $(id).title = ro ? why : ""; }
  $("reply").textContent = ro ? why : "";
}

function setReplay() {
  // a recorded run: the timeline's controls instead of the world's (which a replay cannot change)
  replay = true;
  $("replaybar").hidden = false;
  // one set of controls: the timeline's; the world's (pause, resize) are not shown at all
  for (const id of ["pause", "resize", "w", "h"]) { $(id).disabled = true; $(id).title = REPLAY_WHY; }
  for (const id of ["pause", "resize"]) $(id).hidden = true;
  for (const id of ["w", "h"]) $(id).parentElement.hidden = true;
  $("badge").hidden = false;
  $("world").title = REPLAY_WHY;
  document.querySelector(".hint").firstChild.textContent = "Replay: play, pause, step, change the speed or seek. ";
  for (const id of ["rplay", "rstep", "rspeed", "rseek"]) { $(id).disabled = readOnly; if (readOnly) $(id).title = "read-only"; }
}

function onTimeline(r) {
  if (!r) return;
  window.fleet.replay = r;
  const seek = $("rseek");
  seek.min = String(r.start); seek.max = String(r.end);
  if (!seeking) seek.value = String(r.t);
  $("rtime").textContent = `${r.t.toFixed(1)} s of ${r.end.toFixed(1)} s · ${r.speed}x`;
  $("rtick").textContent = String(r.tick);
  const ended = !r.playing && r.t >= r.end - 1e-6;
  $("rplay").textContent = r.playing ? "Pause" : (ended ? "Play again" : "Play");
  $("rend").hidden = !ended;
  $("rwarn").textContent = (r.warnings || []).join(" ");
}

function send(m) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(m)); }

function onFrame(m) {
  if (m.obstacles) state.obstacles = m.obstacles;
  if (m.world) state.world = m.world;
  state.trails = m.trails || state.trails;
  state.chart = m.chart || [];
  state.reports = m.reports || {};
  state.alive = m.alive || [];
  state.status = m.status || {};
  state.approach = m.approach; state.states = m.states;
  window.fleet.frames += 1;
  window.fleet.agents = state.world ? state.world.agents.id.length : 0;
  window.fleet.obstacles = state.obstacles ? state.obstacles.id.length : 0;
  window.fleet.chartPoints = state.chart.length;
  window.fleet.positions = state.world ? state.world.agents.xy : [];
  window.fleet.stations = state.world && state.world.cargo ? state.world.cargo.stations.name.length : 0;
  window.fleet.delivered = state.world && state.world.cargo ? state.world.cargo.delivered : null;
  track();
  window.fleet.bagsPoints = state.bags.length;
  window.fleet.heatCells = state.heat ? state.heat.col.filter((v) => v).length + state.heat.wait.filter((v) => v).length : 0;
  window.fleet.status = state.status;
  if (m.replay) onTimeline(m.replay);
  drawFigures(); drawWorld(); drawCharts(); drawTable();
  send({ type: "ack" });  // flow control: the next frame only once this one is drawn
}

function onReply(m) {
  window.fleet.lastReply = m;
  if (replay && m.ok && m.result) onTimeline(m.result);
  if (replay && m.ok) { $("reply").textContent = ""; return; }  // (the timeline says where it is)
  $("reply").textContent = m.ok ? `${m.cmd}: done` : `${m.cmd} refused: ${m.error}`;
}

function drawFigures() {
  const s = state.status, w = state.world;
  $("run").textContent = replay ? `${s.run || ""} · ${state.approach} · recorded ${s.clock || ""}`
    : `${s.run || ""} · ${state.approach} · ${s.clock || ""}`;
  const rate = state.chart.length ? state.chart[state.chart.length - 1][4] : 0;
  const f = [["sim s", s.sim_seconds], ["tick", s.tick], ["ticks/s", rate], ["agents alive", s.agents_alive],
             ["obstacles", s.obstacles], ["collisions", s.collisions], ["leaves", s.leaves],
             ["coll./px", (s.collisions_per_distance || 0).toFixed(4)],
             // contact and jams (docs/formats.md, "Contacts, stuck carts and deadlocks")
             ["contacts", s.contacts ?? 0], ["stuck cart-s", Math.round(s.stuck_seconds || 0)],
             ["deadlocks", s.deadlocks ?? 0],
             ["deadline misses", s.deadline_misses], ["rejected", s.rejected_messages]];
  if (w && w.cargo) {  // a scenario's throughput so far
    const hours = (s.sim_seconds || 0) / 3600;
    f.push(["bags delivered", `${w.cargo.delivered} of ${w.cargo.bags}`],
           ["per hour", hours > 0 ? Math.round(w.cargo.delivered / hours) : 0]);
  }
  $("figures").replaceChildren(...f.map(([k, v]) => {
    const span = el("span", `${k} `);
    span.append(el("b", v ?? "…"));
    return span;
  }));
  $("pause").textContent = w && w.paused ? "Resume" : "Pause";
  if (w && !$("w").value) { $("w").value = Math.round(w.size[0]); $("h").value = Math.round(w.size[1]); }
}

function track() {
  // what the throughput chart and the heatmap count, frame by frame (a seek back starts them afresh)
  const w = state.world, t = state.status.sim_seconds;
  if (!w || t === undefined || t === null) return;
  const last = state.bags.length ? state.bags[state.bags.length - 1][0] : -1;
  const cols = Math.ceil(w.size[0] / HEAT_CELL), rows = Math.ceil(w.size[1] / HEAT_CELL);
  if (t < last || !state.heat || state.heat.cols !== cols || state.heat.rows !== rows) {
    state.bags = [];
    state.heat = { cols, rows, col: new Float64Array(cols * rows), wait: new Float64Array(cols * rows), t: -1 };
  }
  if (w.cargo && t > last) {
    state.bags.push([t, w.cargo.delivered]);
    if (state.bags.length > 4000) state.bags.splice(0, state.bags.length - 4000);
  }
  if (t > state.heat.t) {  // (once per frame of new time: a paused world adds nothing)
    state.heat.t = t;
    const a = w.agents;
    for (let i = 0; i < a.id.length; i++) {
      const cx = Math.floor(a.xy[i][0] / HEAT_CELL), cy = Math.floor(a.xy[i][1] / HEAT_CELL);
      if (cx < 0 || cy < 0 || cx >= cols || cy >= rows) continue;
      if (a.colliding[i]) state.heat.col[cy * cols + cx] += 1;
      else if (a.waiting[i]) state.heat.wait[cy * cols + cx] += 1;
    }
  }
}

function drawHeatmap(g) {
  const h = state.heat;
  if (!h) return;
  const top = Math.max(1, ...h.col), topw = Math.max(1, ...h.wait);
  window.fleet.heatDrawn = 0;
  for (let k = 0; k < h.cols * h.rows; k++) {
    if (h.wait[k] || h.col[k]) window.fleet.heatDrawn += 1;
    const x = (k % h.cols) * HEAT_CELL, y = Math.floor(k / h.cols) * HEAT_CELL;
    if (h.wait[k]) { g.fillStyle = `rgba(31,111,235,${0.15 + 0.5 * h.wait[k] / topw})`; g.fillRect(x, y, HEAT_CELL, HEAT_CELL); }
    if (h.col[k]) { g.fillStyle = `rgba(207,34,46,${0.15 + 0.6 * h.col[k] / top})`; g.fillRect(x, y, HEAT_CELL, HEAT_CELL); }
  }
}

function drawBags() {
  // bags per hour over a trailing window of simulated time, from the frames' running count
  const f = $("f-bags"), w = state.world;
  f.hidden = !(w && w.cargo);
  if (f.hidden) return;
  const b = state.bags, rate = [];  // (lineChart clears the canvas, and draws nothing below two points)
  let j = 0;
  for (let i = 0; i < b.length; i++) {
    while (b[i][0] - b[j][0] > BAGS_WINDOW_S) j++;
    const dt = b[i][0] - b[j][0];
    rate.push([b[i][0], dt > 0 ? (b[i][1] - b[j][1]) * 3600 / dt : 0]);
  }
  lineChart("c-bags", [1], ["#db6d28"], rate);
}

function drawWorld() {
  const c = $("world"), g = c.getContext("2d"), w = state.world;
  if (!w) return;
  if (c.width !== Math.round(w.size[0]) || c.height !== Math.round(w.size[1])) {
    c.width = Math.round(w.size[0]); c.height = Math.round(w.size[1]);
  }
  g.clearRect(0, 0, c.width, c.height);
  const o = state.obstacles;
  if (o) {
    for (let i = 0; i < o.id.length; i++) {
      g.fillStyle = o.border[i] ? "#8a94a6" : "#222";
      g.beginPath(); g.arc(o.xy[i][0], o.xy[i][1], o.r[i], 0, 2 * Math.PI); g.fill();
    }
  }
  const cargo = w.cargo;
  if (cargo) {  // a scenario's stations (pickups green, dropoffs orange) and the bags waiting at each
    const st = cargo.stations;
    g.font = "10px sans-serif";
    for (let i = 0; i < st.name.length; i++) {
      const [x, y] = st.xy[i], r = st.r[i];
      g.fillStyle = st.role[i] === "pickup" ? "rgba(45,164,78,0.25)" : "rgba(219,109,40,0.25)";
      g.strokeStyle = st.role[i] === "pickup" ? "#2da44e" : "#db6d28"; g.lineWidth = 1.5;
      g.beginPath(); g.rect(x - r, y - r, 2 * r, 2 * r); g.fill(); g.stroke();
      g.fillStyle = "#333";
      g.fillText(st.waiting[i] ? `${st.name[i]} · ${st.waiting[i]} waiting` : st.name[i], x - r, y - r - 3);
    }
  }
  if ($("showheat").checked) drawHeatmap(g);
  const a = w.agents, labels = $("labels").checked, placed = [];
  if ($("showtrails").checked) {
    for (let i = 0; i < a.id.length; i++) {
      const t = state.trails[String(a.id[i])];
      if (!t || t.length < 2) continue;
      g.strokeStyle = a.colour[i]; g.globalAlpha = 0.45; g.lineWidth = 2; g.beginPath();
      g.moveTo(t[0][0], t[0][1]);
      for (let k = 1; k < t.length; k++) {
        if (Math.hypot(t[k][0] - t[k - 1][0], t[k][1] - t[k - 1][1]) > 50) g.moveTo(t[k][0], t[k][1]);  // a respawn
        else g.lineTo(t[k][0], t[k][1]);
      }
      g.stroke(); g.globalAlpha = 1;
    }
  }
  for (let i = 0; i < a.id.length; i++) {
    const [x, y] = a.xy[i], h = a.heading[i] * Math.PI / 180;
    g.save(); g.translate(x, y); g.rotate(h);
    g.fillStyle = a.colour[i]; g.fillRect(-5, -5, 10, 10);
    if (a.colliding[i]) { g.strokeStyle = "#e00"; g.lineWidth = 2.5; g.strokeRect(-7, -7, 14, 14); }
    if (a.jam && a.jam[i]) {  // stuck (orange) or deadlocked (purple): a second, wider outline
      g.strokeStyle = a.jam[i] === 2 ? JAM_DEAD : JAM_STUCK; g.lineWidth = 2; g.strokeRect(-10, -10, 20, 20);
    }
    if (cargo && cargo.task[i]) {  // on its way to a bag (hollow) or carrying one (filled)
      g.fillStyle = "#fff"; g.strokeStyle = "#000"; g.lineWidth = 1;
      g.beginPath(); g.arc(0, 0, 2.5, 0, 2 * Math.PI);
      if (cargo.task[i] === 2) g.fill();
      g.stroke();
    }
    if (a.id[i] === state.selected) { g.strokeStyle = "#000"; g.lineWidth = 1.5; g.strokeRect(-9, -9, 18, 18); }
    g.strokeStyle = "#000"; g.lineWidth = 1.5; g.beginPath(); g.moveTo(0, 0); g.lineTo(12, 0); g.stroke();
    g.restore();
    if (labels && a.action && a.action[i] !== null && a.action[i] !== undefined) {
      const r = a.reward[i];
      const text = `${ACTIONS[a.action[i]]} ${r === null ? "" : Math.round(r * 10) / 10}`;
      g.font = "10px sans-serif";
      const box = [x + 8, y - 18, x + 8 + g.measureText(text).width, y - 6];
      // a label that would overlap one already drawn is left out (the selected agent's always shows)
      if (a.id[i] === state.selected || !placed.some((b) => box[0] < b[2] && b[0] < box[2] && box[1] < b[3] && b[1] < box[3])) {
        placed.push(box);
        g.fillStyle = r !== null && r < 0 ? "#c00" : "#333";
        g.fillText(text, x + 8, y - 8);
      }
    }
  }
}

function tickText(v) {
  const a = Math.abs(v);
  if (a === 0) return "0";
  return a >= 1000 ? `${Math.round(v / 100) / 10}k` : a >= 10 ? String(Math.round(v)) : a >= 0.1 ? v.toFixed(2) : v.toFixed(4);
}

function lineChart(id, series, colours, pts = state.chart) {
  // a y-axis on the left (0, half, max of the first series; its unit is the figure's caption),
  // the time axis below in simulated seconds, the last value of each series at the top right
  const c = $(id), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  if (pts.length < 2) return;
  const left = 36, top = 8, bottom = c.height - 14;
  const x0 = pts[0][0], x1 = pts[pts.length - 1][0] || 1;
  const first = Math.max(1e-9, ...pts.map((p) => p[series[0]]));
  g.strokeStyle = "#ccc"; g.lineWidth = 1; g.fillStyle = "#666"; g.font = "9px sans-serif"; g.textAlign = "right";
  for (const f of [0, 0.5, 1]) {
    const y = bottom - (bottom - top) * f;
    g.beginPath(); g.moveTo(left, y); g.lineTo(c.width - 4, y); g.stroke();
    g.fillText(tickText(first * f), left - 3, y + 3);
  }
  g.textAlign = "left";
  series.forEach((col, n) => {
    const vs = pts.map((p) => p[col]);
    const max = n === 0 ? first : Math.max(1e-9, ...vs);   // (a second series on its own scale, labelled)
    g.strokeStyle = colours[n]; g.lineWidth = 1.5; g.beginPath();
    pts.forEach((p, k) => {
      const x = left + (c.width - 4 - left) * (p[0] - x0) / Math.max(1e-9, x1 - x0);
      const y = bottom - (bottom - top) * p[col] / max;
      k ? g.lineTo(x, y) : g.moveTo(x, y);
    });
    g.stroke();
    g.fillStyle = colours[n]; g.font = "10px sans-serif";
    g.fillText(`${n ? "max " + tickText(max) + " · " : ""}${tickText(vs[vs.length - 1])}`, c.width - 90, 10 + 11 * n);
  });
  g.fillStyle = "#888"; g.font = "9px sans-serif";
  g.fillText(`${Math.round(x0)} s`, left, c.height - 2);
  g.textAlign = "right"; g.fillText(`${Math.round(x1)} s`, c.width - 4, c.height - 2); g.textAlign = "left";
}

function drawCharts() {
  lineChart("c-collisions", [1], ["#333"]);
  lineChart("c-leaves", [2], ["#1f6feb"]);
  lineChart("c-cpd", [3], ["#8250df"]);
  lineChart("c-rate", [4, 5], ["#2da44e", "#cf222e"]);
  lineChart("c-jams", [6, 8], ["#d97706", JAM_DEAD]);
  drawBags();
}

// The agents' table is updated in place, keyed by agent id: a row is made once, when its agent
// first shows, its cells' text changed as frames arrive, and it is removed when its agent leaves
// (a row rebuilt on every frame was detached under a click in progress, and the click was lost).
const tableRows = new Map();  // agent id -> { tr, swatch, colour, cells }

function tableRow(id) {
  let row = tableRows.get(id);
  if (row) return row;
  const tr = el("tr"), first = el("td"), swatch = el("span", null, "swatch");
  tr.dataset.id = String(id);
  first.append(swatch, String(id));
  const cells = Array.from({ length: 8 }, () => el("td"));
  tr.append(first, ...cells);
  row = { tr, swatch, colour: null, cells };
  tableRows.set(id, row);
  return row;
}

function setText(node, value) {
  const text = String(value);
  if (node.textContent !== text) node.textContent = text;  // (text only, and only when it changed)
}

function markSelected() {
  for (const [id, row] of tableRows) row.tr.classList.toggle("sel", id === state.selected);
}

function drawTable() {
  const w = state.world; if (!w) return;
  const a = w.agents, alive = new Set(state.alive), body = $("agents").tBodies[0];
  const known = (v) => v !== null && v !== undefined;
  const present = new Set(a.id);
  for (const [id, row] of tableRows) {
    if (!present.has(id)) { row.tr.remove(); tableRows.delete(id); }  // its agent left
  }
  let next = body.firstChild;  // the rows in the frame's order: only a row out of place is moved
  a.id.forEach((id, i) => {
    const r = state.reports[String(id)] || {};
    const act = a.action && known(a.action[i]) ? (ACTIONS[a.action[i]] || "") : "";
    const rew = a.reward && known(a.reward[i]) ? Math.round(a.reward[i] * 10) / 10 : "";
    const jam = a.jam ? a.jam[i] : 0;
    const st = jam === 2 ? "deadlocked" : jam === 1 ? "stuck"
      : a.colliding[i] ? "colliding" : (a.waiting[i] ? "waiting" : "moving");
    const row = tableRow(id);
    row.tr.classList.toggle("sel", id === state.selected);
    row.tr.classList.toggle("dead", !alive.has(id));
    const colour = String(a.colour[i]);
    if (row.colour !== colour) {
      row.swatch.style.background = colour;  // CSSOM: an invalid colour is simply ignored
      row.colour = colour;
    }
    [alive.has(id) ? "yes" : "no", st, act, rew, a.misses ? a.misses[i] : "",
      known(r.coverage) ? `${r.coverage} / ${state.states}` : "", r.rss ?? "", r.steps ?? ""]
      .forEach((v, k) => setText(row.cells[k], v));
    if (row.tr === next) next = next.nextSibling;
    else body.insertBefore(row.tr, next);
  });
}

function drawHeat() {
  const c = $("heat"), g = c.getContext("2d"), t = state.qtable;
  g.clearRect(0, 0, c.width, c.height);
  if (!t) {
    $("qinfo").textContent = replay ? "no checkpoint of this agent yet at this time" : "no answer from this agent";
    return;
  }
  const n = t.states, cardinal = t.approach === "cardinal", paper16 = cardinal && n === 16;
  // cardinal: a square-ish grid of the states (16: 4 x 4, 81: 9 x 9); angle-distance: 25 x 20
  const cols = cardinal ? Math.ceil(Math.sqrt(n)) : 20, rows = cardinal ? Math.ceil(n / cols) : 25;
  const best = [], vmax = [];
  for (let s = 0; s < n; s++) {
    const q = t.q.slice(s * 4, s * 4 + 4);
    let b = 0; for (let k = 1; k < 4; k++) if (q[k] > q[b]) b = k;
    best.push(b); vmax.push(q[b]);
  }
  const lo = Math.min(...vmax), hi = Math.max(...vmax);
  const cw = c.width / cols, ch = (c.height - 30) / rows;
  for (let s = 0; s < n; s++) {
    const r = Math.floor(s / cols), k = s % cols;
    const v = hi > lo ? (vmax[s] - lo) / (hi - lo) : 0.5;
    g.fillStyle = t.visits[s] ? `hsl(${240 - 240 * v}, 70%, 55%)` : "#eee";
    g.fillRect(k * cw, r * ch, cw - 1, ch - 1);
    if (t.visits[s]) { g.fillStyle = "#000"; g.font = `${Math.min(10, ch - 1)}px sans-serif`; g.fillText(SHORT[best[s]], k * cw + 2, r * ch + ch - 2); }
    if (paper16) {
      g.fillStyle = "#333"; g.font = "9px sans-serif";
      const bits = ["F", "R", "B", "L"].filter((_, j) => s & (8 >> j)).join("") || "free";
      g.fillText(bits, k * cw + 14, r * ch + 12);
    }
  }
  // the colour legend: max Q from lo (blue) to hi (red); grey: a state never visited
  const ly = c.height - 26, lw = c.width - 120;
  for (let k = 0; k < lw; k++) { g.fillStyle = `hsl(${240 - 240 * k / lw}, 70%, 55%)`; g.fillRect(40 + k, ly, 1, 8); }
  g.fillStyle = "#555"; g.font = "9px sans-serif";
  g.fillText(lo.toFixed(1), 2, ly + 8); g.fillText(hi.toFixed(1), 44 + lw, ly + 8);
  g.fillStyle = "#eee"; g.fillRect(c.width - 40, ly, 10, 8); g.fillStyle = "#555"; g.fillText("none", c.width - 28, ly + 8);
  g.fillStyle = "#555"; g.font = "10px sans-serif";
  g.fillText(paper16 ? "16 partition states (F R B L present)"
    : cardinal ? `${n} partition states (the partitions' values read as digits, Front first)`
    : "rows: angle (15°), columns: distance (5 px)", 2, c.height - 3);
  $("qinfo").textContent = `best action per state (K L R W); colour: max Q, ${lo.toFixed(1)} to ${hi.toFixed(1)}; ` +
    `${t.visits.filter((v) => v).length} of ${n} states visited` +
    (t.tick !== undefined ? `; as of its checkpoint at tick ${t.tick}` : "");
}

function worldXY(ev) {
  const c = $("world"), r = c.getBoundingClientRect();
  return [(ev.clientX - r.left) * c.width / r.width, (ev.clientY - r.top) * c.height / r.height];
}

$("world").addEventListener("click", (ev) => {
  if (readOnly) return;
  if (replay) { $("reply").textContent = REPLAY_WHY; return; }
  const [x, y] = worldXY(ev);
  send(ev.shiftKey ? { type: "command", cmd: "remove_obstacle", x, y } : { type: "command", cmd: "add_obstacle", x, y });
});
$("pause").addEventListener("click", () => send({ type: "command", cmd: state.world && state.world.paused ? "resume" : "pause" }));
$("resize").addEventListener("click", () => send({ type: "command", cmd: "resize", w: +$("w").value, h: +$("h").value }));
$("agents").addEventListener("click", (ev) => {
  const tr = ev.target.closest("tr[data-id]"); if (!tr) return;
  state.selected = +tr.dataset.id; state.qtable = null;
  $("qsel").textContent = `agent ${state.selected}`;
  markSelected();  // the highlight at once, not with the next frame
  send({ type: "qtable", id: state.selected });
});
setInterval(() => { if (state.selected !== null) send({ type: "qtable", id: state.selected }); }, 2000);
$("rplay").addEventListener("click", () => send({ type: "command", cmd: window.fleet.replay && window.fleet.replay.playing ? "pause" : "play" }));
$("rstep").addEventListener("click", () => send({ type: "command", cmd: "step" }));
$("rspeed").addEventListener("change", () => send({ type: "command", cmd: "speed", speed: +$("rspeed").value }));
$("rseek").addEventListener("input", () => { seeking = true; send({ type: "command", cmd: "seek", t: +$("rseek").value }); });
$("rseek").addEventListener("change", () => {
  seeking = false; send({ type: "command", cmd: "seek", t: +$("rseek").value });
  if (state.selected !== null) send({ type: "qtable", id: state.selected });  // the table as of the new time
});
connect();
