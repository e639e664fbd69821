// rtc operator console: draws the live state from the websocket and turns clicks into actions.
// World frame, metres, drawn as in the scene PNGs (rtcjax/scene/render.py): x (forward, into the
// shelf) to the right, y upwards; the open front of the shelf is on the left.
"use strict";
(() => {
  const COLORS = {
    floor: "#efe6d2", wall: "#8d8d8d", wallEdge: "#505050", object: "#90a4ae", objectEdge: "#37474f",
    goal: "#ffca28", goalEdge: "#e65100", selected: "#1565c0", gripper: "#5c6bc0", ee: "#d81b60",
    plan: "#43a047", ghost: "rgba(21, 101, 192, 0.25)",
  };
  const HIT_PX = 4;          // click tolerance around an object (CSS px)
  const token = new URLSearchParams(location.search).get("token");
  const $ = (id) => document.getElementById(id);
  const canvas = $("view");
  const ctx = canvas.getContext("2d");

  let state = null;          // last {"type": "state"} snapshot
  let receivedAt = 0;        // performance.now() when it came
  let shownId = null;        // the robot shown: set once at the start, then only by the person (list, Next)
  let selected = null;       // {robot, request, name}: the object of the first click
  let hover = null;          // world point under the mouse
  let tf = { scale: 100, xLo: 0, yHi: 1 };  // world → canvas transform (CSS px)
  let ws = null;

  // -- coordinates -----------------------------------------------------------
  function worldToCanvas(x, y) { return { x: (x - tf.xLo) * tf.scale, y: (tf.yHi - y) * tf.scale }; }
  function canvasToWorld(u, v) { return { x: tf.xLo + u / tf.scale, y: tf.yHi - v / tf.scale }; }
  window.rtcWorldToCanvas = worldToCanvas;   // canvas CSS pixels from the canvas's top-left corner
  window.rtcCanvasToWorld = canvasToWorld;
  window.rtcState = () => state;
  window.rtcCurrentRobot = () => { const r = current(); return r ? r.robot : null; };

  // -- which robot is shown ----------------------------------------------------
  // The view never switches by itself (a click meant for one robot must not land in another's view):
  // the first robot shown is the longest-waiting one (else the first); then only a click in the robot
  // list or "Next waiting" (N) changes it.
  function waitingRobots() {
    return state.robots.filter((r) => r.waiting).sort((a, b) => b.waiting_s - a.waiting_s || a.robot - b.robot);
  }

  function current() {
    if (!state) return null;
    if (shownId === null) {
      const first = waitingRobots()[0] || state.robots[0];
      if (!first) return null;
      shownId = first.robot;
    }
    return state.robots.find((r) => r.robot === shownId) || null;
  }

  function showRobot(id) {
    if (id === shownId) return;
    shownId = id;
    selected = null;
    say("", "info");
    render();
  }

  // The next waiting robot after the shown one (longest-waiting first), or null.
  function nextWaiting() {
    const others = waitingRobots().filter((r) => r.robot !== shownId);
    return others[0] || null;
  }

  // What the page says for each phase (data-phase keeps the raw name).
  const PHASE_TEXT = { "backing-off": "backing off" };
  const PHASE_HINT = {
    planning: "Planning.", executing: "Executing its plan.",
    "backing-off": "Backing off from the pushed object; it plans again next.",
    waiting: "", done: "Done.", failed: "Failed.",
  };
  const phaseText = (p) => PHASE_TEXT[p] || p;
  const robotName = (r) => (r.label ? `robot ${r.robot} (${r.label})` : `robot ${r.robot}`);

  function waitedS(r) { return r.waiting ? r.waiting_s + (performance.now() - receivedAt) / 1000 : null; }

  // -- websocket ----------------------------------------------------------------
  function connect() {
    const q = token ? `?token=${encodeURIComponent(token)}` : "";
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(`${proto}//${location.host}/ws${q}`);
    ws.onopen = () => setConn("open", "connected");
    ws.onclose = () => { setConn("closed", "disconnected, retrying…"); setTimeout(connect, 1000); };
    ws.onmessage = (e) => onMessage(JSON.parse(e.data));
  }

  function setConn(kind, text) { $("conn").dataset.state = kind; $("conn").textContent = text; }

  function onMessage(msg) {
    if (msg.type === "state") {
      state = msg;
      receivedAt = performance.now();
      document.body.dataset.version = String(msg.version);
      const r = current();
      if (selected && (!r || r.robot !== selected.robot || r.request !== selected.request)) selected = null;
      render();
    } else if (msg.type === "error") {
      // A refused target ends the selection: the next click picks an object again, never re-sends a push.
      selected = null;
      say(msg.message, "error");
      if (state) { renderInfo(); draw(); }
    } else if (msg.type === "accepted") {
      selected = null;
      say(`sent: ${msg.message}`, "ok");
      render();
    }
  }

  function send(r, name, w) {
    if (!ws || ws.readyState !== WebSocket.OPEN) { say("not connected to the server", "error"); return; }
    ws.send(JSON.stringify({ type: "action", robot: r.robot, request: r.request, object: name, x: w.x, y: w.y }));
  }

  function say(text, kind) { const m = $("message"); m.textContent = text; m.dataset.kind = kind; }

  // -- the page -------------------------------------------------------------------
  function render() {
    renderRobots();
    renderReports();
    layout();
    renderInfo();
    draw();
  }

  function renderRobots() {
    const shown = current();
    const items = state.robots.map((r) => {
      const li = document.createElement("li");
      li.dataset.robot = String(r.robot);
      li.dataset.phase = r.phase;
      li.dataset.waiting = String(r.waiting);
      if (shown && shown.robot === r.robot) li.classList.add("current");
      const name = document.createElement("span"); name.className = "name"; name.textContent = `robot ${r.robot}`;
      const phase = document.createElement("span"); phase.className = "phase"; phase.textContent = phaseText(r.phase);
      const wait = document.createElement("span"); wait.className = "wait";
      li.append(name, phase, wait);
      if (r.label) {
        const label = document.createElement("span"); label.className = "label"; label.textContent = r.label;
        li.title = r.label;
        li.append(label);
      }
      li.addEventListener("click", () => showRobot(r.robot));
      return li;
    });
    $("robots").replaceChildren(...items);
    $("no-robots").hidden = items.length > 0;
    tick();
  }

  function renderReports() {
    const items = state.reports.slice().reverse().map((rep) => {
      const li = document.createElement("li");
      li.dataset.robot = String(rep.robot);
      li.textContent = rep.text;
      return li;
    });
    $("reports").replaceChildren(...items);
  }

  function tick() {
    if (!state) return;
    for (const li of $("robots").children) {
      const r = state.robots.find((r) => String(r.robot) === li.dataset.robot);
      const s = r ? waitedS(r) : null;
      const span = li.querySelector(".wait");
      span.textContent = s === null ? "" : `${Math.floor(s)} s`;
      if (s === null) delete span.dataset.waitingS; else span.dataset.waitingS = s.toFixed(1);
    }
    renderInfo();
  }

  function renderInfo() {
    const r = current();
    let info = "No robot needs help.";
    let hint = "";
    if (r) {
      const s = waitedS(r);
      info = `${robotName(r)} · ${phaseText(r.phase)}` + (s === null ? "" : ` ${Math.floor(s)} s`);
      if (r.reason) info += ` · ${r.reason}`;
      if (r.message) info += ` · ${r.message}`;
      if (!r.waiting) {
        hint = [PHASE_HINT[r.phase] || "Not waiting for help.", r.last_action ? `Last action: ${r.last_action}.` : ""]
          .filter(Boolean).join(" ");
        const n = nextWaiting();
        if (n) hint += ` · robot ${n.robot} is waiting: press N or click it in the list`;
      }
      else if (selected) hint = `Now click where ${selected.name} should go (Esc cancels).`;
      else hint = `Click an object to push, or the goal (${r.scene.goal}) to reach now.`;
    }
    $("info").textContent = info;
    $("hint").textContent = hint;
    $("cancel").disabled = !selected;
    const next = state ? nextWaiting() : null;
    $("next").disabled = !next;
    $("next").textContent = next ? `Next waiting: robot ${next.robot} (N)` : "Next waiting (N)";
    canvas.classList.toggle("idle", !(r && r.waiting));
    canvas.dataset.robot = r ? String(r.robot) : "";
    canvas.dataset.selected = selected ? selected.name : "";
    const n = state ? state.robots.filter((r) => r.waiting).length : 0;
    document.title = n ? `(${n}) rtc operator console` : "rtc operator console";
  }

  // Fit the shown robot's extent into the space left in the window.
  function layout() {
    const r = current();
    const [xLo, xHi, yLo, yHi] = r ? r.scene.extent : [0, 1, 0, 1];
    const box = $("stage").getBoundingClientRect();
    const top = canvas.getBoundingClientRect().top;
    const availW = Math.max(box.width - 32, 200);
    const availH = Math.max(window.innerHeight - top - 110, 200);  // room for legend and controls
    const scale = Math.min(availW / (xHi - xLo), availH / (yHi - yLo));
    const w = Math.round((xHi - xLo) * scale), h = Math.round((yHi - yLo) * scale);
    tf = { scale, xLo, yHi };
    const dpr = window.devicePixelRatio || 1;
    if (canvas.style.width !== `${w}px` || canvas.style.height !== `${h}px`) {
      canvas.style.width = `${w}px`;
      canvas.style.height = `${h}px`;
    }
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
  }

  // -- drawing ----------------------------------------------------------------------
  function path(points) {
    ctx.beginPath();
    points.forEach(([x, y], i) => { const p = worldToCanvas(x, y); i ? ctx.lineTo(p.x, p.y) : ctx.moveTo(p.x, p.y); });
  }

  function shape(o, x, y) {
    if (o.shape === "cylinder") {
      const p = worldToCanvas(x, y);
      ctx.beginPath();
      ctx.arc(p.x, p.y, o.radius * tf.scale, 0, 2 * Math.PI);
    } else {
      path(o.corners.map(([cx, cy]) => [cx - o.x + x, cy - o.y + y]));
      ctx.closePath();
    }
  }

  function draw() {
    const dpr = window.devicePixelRatio || 1;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const r = current();
    if (!r) return;
    const v = r.scene, s = v.shelf;
    path([[s.x_min, s.y_min], [s.x_max, s.y_min], [s.x_max, s.y_max], [s.x_min, s.y_max]]);
    ctx.fillStyle = COLORS.floor; ctx.fill();
    ctx.setLineDash([5, 4]); ctx.strokeStyle = "#a0a0a0"; ctx.lineWidth = 1;
    path([[s.x_min, s.y_min], [s.x_min, s.y_max]]); ctx.stroke();
    ctx.setLineDash([]);
    for (const w of v.walls) {
      path(w.corners); ctx.closePath();
      ctx.fillStyle = COLORS.wall; ctx.fill(); ctx.strokeStyle = COLORS.wallEdge; ctx.stroke();
    }
    if (v.plan.length > 1) {
      path(v.plan); ctx.strokeStyle = COLORS.plan; ctx.lineWidth = 2; ctx.stroke();
    }
    const objects = v.objects.slice().sort((a, b) => a.goal - b.goal);  // goal on top
    for (const o of objects) {
      shape(o, o.x, o.y);
      ctx.fillStyle = o.goal ? COLORS.goal : COLORS.object; ctx.fill();
      const isSel = selected && selected.name === o.name;
      ctx.strokeStyle = isSel ? COLORS.selected : o.goal ? COLORS.goalEdge : COLORS.objectEdge;
      ctx.lineWidth = isSel ? 3 : o.goal ? 2.5 : 1;
      ctx.stroke();
    }
    ctx.fillStyle = "#000"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    for (const o of objects) {
      const p = worldToCanvas(o.x, o.y);
      ctx.font = `${o.goal ? "bold " : ""}12px system-ui, sans-serif`;
      ctx.fillText(o.name, p.x, p.y);
    }
    ctx.lineWidth = 1;
    for (const part of v.robot.gripper) {
      path(part); ctx.closePath();
      ctx.fillStyle = COLORS.gripper; ctx.globalAlpha = 0.85; ctx.fill(); ctx.globalAlpha = 1;
      ctx.strokeStyle = "#000"; ctx.stroke();
    }
    const ee = worldToCanvas(v.robot.ee[0], v.robot.ee[1]);
    ctx.beginPath(); ctx.arc(ee.x, ee.y, 4, 0, 2 * Math.PI); ctx.fillStyle = COLORS.ee; ctx.fill();
    if (selected && hover) {
      const o = v.objects.find((o) => o.name === selected.name);
      if (o) {
        shape(o, hover.x, hover.y); ctx.fillStyle = COLORS.ghost; ctx.fill();
        path([[o.x, o.y], [hover.x, hover.y]]); ctx.strokeStyle = COLORS.selected; ctx.lineWidth = 2; ctx.stroke();
      }
    }
  }

  // -- input: an object, then a point (the goal = reach now) --------------------------
  function outside(o, w) {
    // Distance (m) from w to the object's footprint, 0 inside.
    const dx = w.x - o.x, dy = w.y - o.y;
    if (o.shape === "cylinder") return Math.max(Math.hypot(dx, dy) - o.radius, 0);
    const c = Math.cos(o.yaw), s = Math.sin(o.yaw);
    const lx = Math.abs(c * dx + s * dy) - o.hx, ly = Math.abs(-s * dx + c * dy) - o.hy;
    return Math.hypot(Math.max(lx, 0), Math.max(ly, 0));
  }

  function inPolygon(pts, w) {
    let inside = false;
    for (let i = 0, j = pts.length - 1; i < pts.length; j = i++) {
      const [xi, yi] = pts[i], [xj, yj] = pts[j];
      if ((yi > w.y) !== (yj > w.y) && w.x < ((xj - xi) * (w.y - yi)) / (yj - yi) + xi) inside = !inside;
    }
    return inside;
  }

  function hit(v, w) {
    let best = null, bestD = HIT_PX / tf.scale;
    for (const o of v.objects) {
      const d = outside(o, w);
      if (d < bestD) { best = o; bestD = d; }
    }
    if (best) return { name: best.name, wall: false };
    const wall = v.walls.find((wl) => inPolygon(wl.corners, w));
    return wall ? { name: wall.name, wall: true } : null;
  }

  const fmt = (w) => `(${w.x.toFixed(3)}, ${w.y.toFixed(3)})`;

  function eventWorld(e) {
    const rect = canvas.getBoundingClientRect();
    return canvasToWorld(e.clientX - rect.left, e.clientY - rect.top);
  }

  canvas.addEventListener("click", (e) => {
    const r = current();
    if (!r) return;
    const w = eventWorld(e);
    if (!r.waiting) { say(`robot ${r.robot} is not waiting for help`, "info"); return; }
    if (selected) {
      say(`sending: push ${selected.name} to ${fmt(w)}…`, "info");
      send(r, selected.name, w);
      return;
    }
    const h = hit(r.scene, w);
    if (h === null) {
      say(`nothing at ${fmt(w)}: click an object to push, or the goal (${r.scene.goal}) to reach now`, "error");
    } else if (h.wall || h.name === r.scene.goal) {
      send(r, h.name, w);  // reach now, or a wall the server refuses with its reason
    } else {
      selected = { robot: r.robot, request: r.request, name: h.name };
      say(`${h.name} selected: click the point it should be pushed to`, "info");
    }
    renderInfo();
    draw();
  });

  function cancel() { if (selected) { selected = null; say("selection cancelled", "info"); renderInfo(); draw(); } }
  canvas.addEventListener("contextmenu", (e) => { e.preventDefault(); cancel(); });
  canvas.addEventListener("mousemove", (e) => { hover = eventWorld(e); if (selected) draw(); });
  canvas.addEventListener("mouseleave", () => { hover = null; if (selected) draw(); });
  function showNext() { const n = state ? nextWaiting() : null; if (n) showRobot(n.robot); }
  document.addEventListener("keydown", (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === "Escape") cancel();
    else if (e.key === "n" || e.key === "N") showNext();
  });
  $("cancel").addEventListener("click", cancel);
  $("next").addEventListener("click", showNext);
  window.addEventListener("resize", () => { if (state) { layout(); draw(); } });
  setInterval(tick, 250);
  connect();
})();
