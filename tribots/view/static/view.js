// tribots view: draws the messages of tribots/view/server.py. Plain JavaScript, no libraries.
// Trees and traces are drawn generically: any arbitrator kind, any extra trace key.
"use strict";

const $ = (id) => document.getElementById(id);
const KNOWN_LEVEL = new Set(["node", "t", "chosen", "event", "reason", "previous", "passed", "sub"]);
const KNOWN_PASSED = new Set(["name", "reason"]);
const TRAIL = 150;

const state = {
  tree: null, tick: null, replay: null, ws: null, received: 0, times: [],
  trail: { robot: [], ball: [] }, box: null, playing: null, errors: 0,
};

function fmt(v, d = 3) {
  return (typeof v === "number" && isFinite(v)) ? v.toFixed(d) : "–";
}
function pos(p) {
  return p ? `${fmt(p.x)}, ${fmt(p.y)}` : "–";
}
function text(v) {
  if (v === null || v === undefined) return "";
  return typeof v === "object" ? JSON.stringify(v) : String(v);
}
function extras(obj, known) {
  const out = [];
  if (!obj || typeof obj !== "object") return "";
  for (const [k, v] of Object.entries(obj)) {
    if (known.has(k) || v === null || v === undefined || v === "") continue;
    if (perOption(v)) continue;  // shown beside each option (optionNotes)
    out.push(`${k}: ${text(v)}`);
  }
  return out.join("; ");
}
// A level's key whose value is a list of {name, ...} (the verifier's verdicts, a cost
// arbitrator's costs, anything added later): each entry is shown beside its option.
function perOption(v) {
  return Array.isArray(v) && v.length > 0 && v.every((e) => e && typeof e === "object" && "name" in e);
}
function optionNotes(level, name) {
  const out = [];
  let rejected = false;
  if (!level || typeof level !== "object") return [out, rejected];
  for (const [k, v] of Object.entries(level)) {
    if (k === "passed" || !perOption(v)) continue;
    for (const e of v) {
      if (String(e.name) !== name) continue;
      if (e.ok === false) rejected = true;
      const rest = Object.entries(e).filter(([q]) => q !== "name" && q !== "reason")
        .map(([q, x]) => `${q} ${text(x)}`);
      out.push(`${k}: ${[text(e.reason), ...rest].filter((x) => x).join(", ")}`);
    }
  }
  return [out, rejected];
}

// ---------------------------------------------------------------- the field

function robotNow(m) {
  if (m.truth && m.truth.robot) return [m.truth.robot, "robot (true)"];
  if (m.seen && m.seen.robot) return [m.seen.robot, "robot (seen)"];
  return [m.estimate ? m.estimate.robot : null, "robot (estimate)"];
}
function ballNow(m) {
  if (m.truth && m.truth.ball) return m.truth.ball;
  return m.seen ? m.seen.ball : null;
}

function grow(box, p) {
  if (!p || typeof p.x !== "number" || typeof p.y !== "number") return box;
  if (!box) return { x0: p.x, x1: p.x, y0: p.y, y1: p.y };
  return {
    x0: Math.min(box.x0, p.x), x1: Math.max(box.x1, p.x),
    y0: Math.min(box.y0, p.y), y1: Math.max(box.y1, p.y),
  };
}

function drawField(m) {
  const cv = $("field"), g = cv.getContext("2d"), W = cv.width, H = cv.height;
  const [robot] = robotNow(m), ball = ballNow(m), est = m.estimate;
  for (const p of [robot, ball, est && est.robot, est && est.ball]) state.box = grow(state.box, p);
  let b = state.box || { x0: 0, x1: 0, y0: 0, y1: 0 };
  // at least 6 x 4 m, a metre of margin, the canvas's aspect
  let cx = (b.x0 + b.x1) / 2, cy = (b.y0 + b.y1) / 2;
  let w = Math.max(b.x1 - b.x0 + 2, 6), h = Math.max(b.y1 - b.y0 + 2, 4);
  const s = Math.min(W / w, H / h);
  const X = (x) => W / 2 + (x - cx) * s, Y = (y) => H / 2 - (y - cy) * s;
  g.clearRect(0, 0, W, H);
  g.fillStyle = "#3d8b45"; g.fillRect(0, 0, W, H);
  g.strokeStyle = "rgba(255,255,255,.25)"; g.lineWidth = 1; g.fillStyle = "rgba(255,255,255,.7)";
  g.font = "10px sans-serif";
  for (let x = Math.ceil(cx - W / s / 2); x <= cx + W / s / 2; x++) {
    g.beginPath(); g.moveTo(X(x), 0); g.lineTo(X(x), H); g.stroke(); g.fillText(`${x}`, X(x) + 2, H - 3);
  }
  for (let y = Math.ceil(cy - H / s / 2); y <= cy + H / s / 2; y++) {
    g.beginPath(); g.moveTo(0, Y(y)); g.lineTo(W, Y(y)); g.stroke(); g.fillText(`${y}`, 2, Y(y) - 2);
  }
  const trail = (pts, colour) => {
    g.strokeStyle = colour; g.lineWidth = 1.5; g.beginPath();
    pts.forEach((p, i) => (i ? g.lineTo(X(p.x), Y(p.y)) : g.moveTo(X(p.x), Y(p.y))));
    g.stroke();
  };
  trail(state.trail.robot, "rgba(44,111,187,.6)");
  trail(state.trail.ball, "rgba(240,140,26,.6)");
  const disc = (p, r, fill, dash) => {
    if (!p || p.x === null || p.y === null) return;
    g.beginPath(); g.arc(X(p.x), Y(p.y), Math.max(r * s, 3), 0, 2 * Math.PI);
    if (dash) { g.setLineDash([4, 3]); g.strokeStyle = fill; g.lineWidth = 2; g.stroke(); g.setLineDash([]); }
    else { g.fillStyle = fill; g.fill(); }
    if (typeof p.heading === "number") {
      g.beginPath(); g.moveTo(X(p.x), Y(p.y));
      g.lineTo(X(p.x + r * Math.cos(p.heading)), Y(p.y + r * Math.sin(p.heading)));
      g.strokeStyle = "#fff"; g.lineWidth = 2; g.stroke();
    }
  };
  const cross = (p) => {
    if (!p || p.x === null) return;
    const x = X(p.x), y = Y(p.y);
    g.strokeStyle = "#fff"; g.lineWidth = 1.5; g.beginPath();
    g.moveTo(x - 4, y - 4); g.lineTo(x + 4, y + 4); g.moveTo(x + 4, y - 4); g.lineTo(x - 4, y + 4); g.stroke();
  };
  disc(robot, 0.25, "#2c6fbb", false);
  disc(ball, 0.11, "#f08c1a", false);
  if (est) {
    disc(est.robot, 0.25, "#7a3db8", true);
    if (est.ball) {
      disc(est.ball, 0.11, "#b5651d", true);
      g.strokeStyle = "#b5651d"; g.lineWidth = 1; g.beginPath();
      g.moveTo(X(est.ball.x), Y(est.ball.y));
      g.lineTo(X(est.ball.x + 0.5 * est.ball.vx), Y(est.ball.y + 0.5 * est.ball.vy)); g.stroke();
    }
  }
  cross(m.seen && m.seen.robot); cross(m.seen && m.seen.ball);
  if (robot && m.cmd && !m.cmd.brake && m.cmd.ax !== null) {
    g.strokeStyle = "#ffe34d"; g.lineWidth = 2; g.beginPath(); g.moveTo(X(robot.x), Y(robot.y));
    g.lineTo(X(robot.x + 0.15 * m.cmd.ax), Y(robot.y + 0.15 * m.cmd.ay)); g.stroke();
  }
}

// ---------------------------------------------------------------- the tree

function levelsByNode(trace) {
  const out = {};
  for (let tr = trace, d = 0; tr && typeof tr === "object" && d < 50; tr = tr.sub, d++) {
    out[String(tr.node)] = tr;
  }
  return out;
}
function said(level) {
  return level.reason === undefined ? text(level.event) : `${text(level.event)}: ${text(level.reason)}`;
}

function drawTree(m) {
  const ul = $("tree");
  ul.textContent = "";
  if (!state.tree) return;
  const levels = levelsByNode(m && m.trace);
  const path = (m && m.path) || [];
  const leaf = m ? m.leaf : null;
  const add = (parentUl, b, parent, depth) => {
    if (!b || typeof b !== "object" || depth > 50) return;
    const bname = String(b.name);
    const kids = Array.isArray(b.children) ? b.children : [];
    const li = document.createElement("li");
    const div = document.createElement("div");
    div.className = "node";
    div.dataset.name = bname;
    const name = document.createElement("span");
    name.textContent = bname;
    const kind = document.createElement("span");
    kind.className = "kind";
    kind.textContent = ` [${text(b.kind)}]`;
    if (b.params) kind.title = text(b.params);
    const note = document.createElement("span");
    note.className = "note";
    const extra = document.createElement("span");
    extra.className = "extra";
    div.append(name, kind, note, extra);
    const onPath = path[depth] === bname && (depth === 0 || path[depth - 1] === (parent && String(parent.name)));
    const own = levels[bname];
    const notes = [];
    if (parent === null) {
      if (own) { note.textContent = said(own); notes.push(extras(own, KNOWN_LEVEL)); }
      div.classList.add("active");
    } else {
      const pl = levels[String(parent.name)];
      if (pl && pl.chosen === bname && onPath) {
        div.classList.add("active");
        note.textContent = own ? said(own) : said(pl);
        if (own) notes.push(extras(own, KNOWN_LEVEL));
      } else if (pl) {
        const p = (Array.isArray(pl.passed) ? pl.passed : []).find((q) => q && String(q.name) === bname);
        if (p) { div.classList.add("passed"); note.textContent = `passed over: ${text(p.reason)}`; notes.push(extras(p, KNOWN_PASSED)); }
      }
      const [more, rejected] = optionNotes(pl, bname);
      notes.push(...more);
      if (rejected) div.classList.add("rejected");
    }
    extra.textContent = notes.filter((x) => x).join("; ");
    if (bname === leaf && onPath && !kids.length) div.classList.add("leaf");
    li.append(div);
    if (kids.length) {
      const sub = document.createElement("ul");
      for (const c of kids) add(sub, c, b, depth + 1);
      li.append(sub);
    }
    parentUl.append(li);
  };
  add(ul, state.tree, null, 0);
}

// ---------------------------------------------------------------- timing

function drawTiming(tm, view) {
  if (!tm) return;
  $("compute").textContent = tm.window
    ? `last ${fmt(tm.last_ms, 2)} ms · p50 ${fmt(tm.p50_ms, 2)} · p99 ${fmt(tm.p99_ms, 2)} · max ${fmt(tm.max_ms, 2)} ms (last ${tm.window} cycles, ${tm.mode})`
    : "–";
  $("overruns").textContent = `${tm.overruns} in ${tm.cycles} cycles`;
  if (view) $("viewstats").textContent =
    `${view.taken} of ${view.published} cycles sent, ${view.superseded} superseded, ${view.dropped} dropped for slow viewers, ${view.clients} viewer(s)`;
  const cv = $("timing"), g = cv.getContext("2d"), W = cv.width, H = cv.height;
  g.clearRect(0, 0, W, H);
  const xs = tm.recent_ms || [];
  const top = Math.max(1, (tm.p99_ms || 0) * 1.5, ...xs);
  const bw = W / 100;
  g.fillStyle = "#5b8fd1";
  xs.forEach((v, i) => { const h = (v / top) * (H - 12); g.fillRect(i * bw, H - h, bw - 1, h); });
  if (tm.p99_ms !== null && tm.p99_ms !== undefined) {
    const y = H - (tm.p99_ms / top) * (H - 12);
    g.strokeStyle = "#c33"; g.beginPath(); g.moveTo(0, y); g.lineTo(W, y); g.stroke();
    g.fillStyle = "#c33"; g.font = "10px sans-serif"; g.fillText(`p99 ${fmt(tm.p99_ms, 2)} ms`, W - 80, y - 2);
  }
}

// ---------------------------------------------------------------- messages

function onTick(m) {
  state.received += 1;
  const now = performance.now();
  state.times.push(now);
  while (state.times.length && state.times[0] < now - 1000) state.times.shift();
  const [robot, label] = robotNow(m);
  if (state.tick && typeof m.t === "number" && m.t < state.tick.t) {  // a new episode
    state.trail = { robot: [], ball: [] };
  }
  if (state.replay) state.trail = { robot: [], ball: [] };
  else {
    if (robot) state.trail.robot.push({ x: robot.x, y: robot.y });
    const ball = ballNow(m);
    if (ball) state.trail.ball.push({ x: ball.x, y: ball.y });
    for (const k of ["robot", "ball"]) if (state.trail[k].length > TRAIL) state.trail[k].shift();
  }
  state.tick = m;
  $("updates").textContent = state.received;
  $("frame-seq").textContent = m.frame_seq;
  $("t").textContent = `${fmt(m.t)} s`;
  $("robot-label").textContent = label;
  $("robot-pos").textContent = pos(robot);
  $("estimate-pos").textContent = m.estimate ? pos(m.estimate.robot) : "–";
  $("ball-pos").textContent = pos(ballNow(m));
  $("cmd").textContent = m.cmd ? (m.cmd.brake ? "brake" : `a = (${fmt(m.cmd.ax, 2)}, ${fmt(m.cmd.ay, 2)}) m/s²`) : "–";
  $("leaf").textContent = m.leaf;
  $("path").textContent = (m.path || []).join(" › ");
  if (state.replay && typeof m.index === "number") {
    $("index").textContent = m.index;
    $("slider").value = m.index;
    const end = Array.isArray(state.replay.t) ? state.replay.t[1] : null;
    $("replay-t").textContent = `t ${fmt(m.t, 2)} of ${fmt(end, 2)} s`;
    const r = m.recorded, el = $("recorded");
    const differs = !!(r && r.leaf !== undefined && r.leaf !== m.leaf);
    el.textContent = r && r.leaf !== undefined ? `log: ${r.leaf}${differs ? " (differs!)" : ""}` : "";
    el.className = differs ? "mono warn" : "mono";
  }
  drawField(m);
  drawTree(m);
  drawTiming(m.timing, m.view);
}

function onReplay(m) {
  state.replay = m;
  $("replay").style.display = "block";
  $("mode").textContent = "replay";
  $("slider").max = m.frames - 1;
  $("frames").textContent = m.frames;
}

// A message the page cannot draw is counted and said in the header, and the next one is
// drawn as usual: the page never stops on one.
function pageError(e) {
  state.errors += 1;
  $("errors").textContent = `page errors: ${state.errors} (last: ${e && e.message ? e.message : e})`;
}
window.addEventListener("error", (ev) => pageError(ev.error || ev.message));

function onMessage(ev) {
  let m;
  try { m = JSON.parse(ev.data); } catch (e) { pageError(e); return; }
  if (!m || typeof m !== "object") return;
  try {
    if (m.type === "tree") {
      state.tree = m.root;
      if (m.info && typeof m.info === "object") $("info").textContent = Object.values(m.info).map(text).join(" · ");
      drawTree(state.tick);
    } else if (m.type === "replay") onReplay(m);
    else if (m.type === "tick") onTick(m);
  } catch (e) { pageError(e); }
}

function seek(i) {
  if (state.ws && state.ws.readyState === 1) state.ws.send(JSON.stringify({ seek: i }));
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  state.ws = ws;
  ws.onopen = () => { if (!state.replay) $("mode").textContent = "live"; };
  ws.onmessage = onMessage;
  ws.onclose = () => { $("mode").textContent = "disconnected (retrying)"; setTimeout(connect, 1000); };
}

$("slider").addEventListener("input", (e) => seek(parseInt(e.target.value, 10)));
$("play").addEventListener("click", () => {
  if (state.playing) { clearInterval(state.playing); state.playing = null; $("play").textContent = "play"; return; }
  $("play").textContent = "pause";
  if (state.replay && parseInt($("slider").value, 10) >= state.replay.frames - 1) { $("slider").value = 0; seek(0); }
  state.playing = setInterval(() => {
    const i = parseInt($("slider").value, 10) + 1;
    if (!state.replay || i >= state.replay.frames) { $("play").click(); return; }
    seek(i);
  }, 40);
});
setInterval(() => { $("rate").textContent = state.times.length; }, 250);
connect();
