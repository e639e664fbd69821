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

  // A row's fields (the server leaves out those that are null).
  const ROW = { label: null, phase_s: 0, waiting: false, request: null, waiting_s: null, reason: null, message: null,
                gain: null, last_action: null, order: null, iteration: null, cost: null, order_s: null };
  const GUARD_MS = 700;       // after the view switched by itself, clicks wait this long (a click meant for
                             // the robot just answered must not land on the next one)
  let state = null;          // {version, queue, allocator, allocator_text, phases, reports, robots: Map id → row}
  const receivedAt = new Map();  // robot → performance.now() when its row came
  let scene = null;          // {robot, version, request, scene}: the drawing of the robot shown (the only one sent)
  let shownId = null;        // the robot shown
  let shownBy = "auto";      // "auto": following the queue; "person": picked in a list (stays until answered or N)
  let switchedAt = -1e9;     // performance.now() of the last switch the page made by itself
  let answered = null;       // {robot, request} just accepted (left out of the queue until the server says so)
  let selected = null;       // {robot, request, name}: the object of the first click
  let hover = null;          // world point under the mouse
  let tf = { scale: 100, xLo: 0, yHi: 1 };  // world → canvas transform (CSS px)
  let ws = null;

  // -- coordinates -----------------------------------------------------------
  function worldToCanvas(x, y) { return { x: (x - tf.xLo) * tf.scale, y: (tf.yHi - y) * tf.scale }; }
  function canvasToWorld(u, v) { return { x: tf.xLo + u / tf.scale, y: tf.yHi - v / tf.scale }; }
  window.rtcWorldToCanvas = worldToCanvas;   // canvas CSS pixels from the canvas's top-left corner
  window.rtcCanvasToWorld = canvasToWorld;
  window.rtcState = () => state && {
    type: "state", version: state.version, queue: state.queue, allocator: state.allocator, reports: state.reports,
    robots: sortedRows().map((r) => (scene && scene.robot === r.robot ? { ...r, scene: scene.scene } : r)),
  };
  window.rtcCurrentRobot = () => { const r = current(); return r ? r.robot : null; };
  window.rtcGuardLeftMs = () => Math.max(0, GUARD_MS - (performance.now() - switchedAt));  // clicks held back this long

  function sortedRows() { return Array.from(state.robots.values()).sort((a, b) => a.robot - b.robot); }
  const row = (id) => (state ? state.robots.get(id) || null : null);

  // -- which robot is shown ----------------------------------------------------
  // The queue is the server's: open requests in the allocator's order (first come, first served, or the highest
  // predicted gain first). The first robot shown is its head (else the first robot). Following the queue (the
  // checkbox, on by default), an answer moves the view to the next head, and a view the page chose moves to
  // the head when its robot stops waiting; a robot the person picked in the robot list stays until they press N
  // or pick from the queue.
  // After the page switched by itself, clicks wait GUARD_MS.
  function queued() {
    if (!state) return [];
    return state.queue.map(row).filter((r) => r && r.waiting &&
      !(answered && answered.robot === r.robot && answered.request === r.request));
  }
  const isWaiting = (r) => r && r.waiting && !(answered && answered.robot === r.robot && answered.request === r.request);

  function current() {
    if (!state) return null;
    if (shownId === null) {
      const first = queued()[0] || sortedRows()[0];
      if (!first) return null;
      setShown(first.robot, "auto", false);
    }
    const r = row(shownId);
    if (!r) return null;
    return scene && scene.robot === r.robot ? { ...r, scene: scene.scene } : { ...r, scene: null };
  }

  function setShown(id, by, guard) {
    shownBy = by;
    if (id === shownId) return;
    shownId = id;
    selected = null;
    if (guard) switchedAt = performance.now();
    if (!scene || scene.robot !== id) scene = null;
    watch();
  }

  function showRobot(id, by = "person") {
    const same = id === shownId;
    setShown(id, by, false);
    if (same) return;
    say("", "info");
    render();
  }

  // Following the queue: move to its head when the robot shown no longer waits (and the page chose it).
  // Returns the robot it moved to, or null.
  function follow() {
    if (!$("follow").checked || shownBy !== "auto" || shownId === null) return null;
    const r = row(shownId);
    if (isWaiting(r)) return null;
    const head = queued()[0];
    if (!head || head.robot === shownId) return null;
    setShown(head.robot, "auto", true);
    return head.robot;
  }

  // The next waiting robot after the shown one (in the queue's order), or null.
  function nextWaiting() {
    const others = queued().filter((r) => r.robot !== shownId);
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
  const ordinal = (n) => `#${n}`;

  function waitedS(r) {
    return r.waiting ? r.waiting_s + (performance.now() - (receivedAt.get(r.robot) || 0)) / 1000 : null;
  }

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

  // Tell the server which robot's drawing this page needs (the only geometry it is sent).
  function watch() {
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ type: "watch", robot: shownId }));
  }

  function onMessage(msg) {
    if (msg.type === "state") {
      const now = performance.now();
      const fresh = !state || msg.full;
      if (fresh) state = { robots: new Map(), phases: msg.phases || [], reports: [] };
      for (const r of msg.robots) { state.robots.set(r.robot, { ...ROW, ...r }); receivedAt.set(r.robot, now); }
      state.version = msg.version;
      state.queue = msg.queue;
      state.allocator = msg.allocator;
      state.allocator_text = msg.allocator_text;
      if (msg.reports) state.reports = msg.reports;
      if (answered) { const a = row(answered.robot); if (!a || a.request !== answered.request) answered = null; }
      document.body.dataset.version = String(msg.version);
      if (fresh) watch();
      const moved = follow();
      if (moved !== null) say(`robot ${moved} is next in the queue`, "info");
      const r = current();
      if (selected && (!r || r.robot !== selected.robot || r.request !== selected.request)) selected = null;
      render(fresh ? null : msg.robots.map((x) => x.robot), Boolean(msg.reports) || fresh);
    } else if (msg.type === "scene") {
      if (msg.robot !== shownId) return;
      scene = msg;
      layout();
      renderInfo();
      draw();
    } else if (msg.type === "error") {
      // A refused target ends the selection: the next click picks an object again, never re-sends a push.
      selected = null;
      say(msg.message, "error");
      if (state) { renderInfo(); draw(); }
    } else if (msg.type === "accepted") {
      selected = null;
      const r = row(msg.robot);
      if (r) answered = { robot: r.robot, request: r.request };
      const moved = follow();
      say(`sent: ${msg.message}` + (moved === null ? "" : ` · next: robot ${moved}`), "ok");
      render([], false);
    }
  }

  function send(r, name, w) {
    if (!ws || ws.readyState !== WebSocket.OPEN) { say("not connected to the server", "error"); return; }
    ws.send(JSON.stringify({ type: "action", robot: r.robot, request: r.request, object: name, x: w.x, y: w.y }));
  }

  function say(text, kind) { const m = $("message"); m.textContent = text; m.dataset.kind = kind; }

  // -- the page -------------------------------------------------------------------
  // changed: robot ids whose rows changed (null: every row); reports: whether the outcomes changed.
  function render(changed = null, reports = true) {
    renderRobots(changed);
    renderQueue();
    renderCounts();
    if (reports) renderReports();
    layout();
    renderInfo();
    draw();
  }

  const items = new Map();   // robot → its <li> in #robots

  function cell(li, cls, text) {
    const span = li.querySelector(`.${cls}`);
    if (span.textContent !== text) span.textContent = text;
  }

  function makeItem(id) {
    const li = document.createElement("li");
    li.dataset.robot = String(id);
    for (const cls of ["name", "phase", "order", "iter", "cost", "time", "wait", "label"]) {
      const span = document.createElement("span"); span.className = cls; li.append(span);
    }
    li.querySelector(".phase").append(document.createElement("i"), document.createElement("span"));
    li.querySelector(".phase i").className = "chip";
    li.querySelector(".name").textContent = `robot ${id}`;
    li.addEventListener("click", () => showRobot(id));
    return li;
  }

  function fillItem(li, r) {
    li.dataset.phase = r.phase;
    li.dataset.waiting = String(r.waiting);
    li.dataset.iteration = r.iteration === null ? "" : String(r.iteration);
    const t = li.querySelector(".phase span");
    if (t.textContent !== phaseText(r.phase)) t.textContent = phaseText(r.phase);
    cell(li, "order", r.order === null ? "" : String(r.order));
    cell(li, "iter", r.iteration === null ? "" : String(r.iteration));
    cell(li, "cost", r.cost === null ? "" : r.cost.toFixed(1));
    cell(li, "time", r.order_s === null ? "" : r.order_s.toFixed(1));
    cell(li, "label", r.label || "");
    if (r.label) li.title = r.label; else li.removeAttribute("title");
  }

  function renderRobots(changed) {
    const list = $("robots");
    const ids = changed === null ? null : changed.filter((id) => state.robots.has(id));
    if (ids === null || ids.some((id) => !items.has(id))) {   // a new robot (or a full state): rebuild in id order
      items.clear();
      const lis = sortedRows().map((r) => { const li = makeItem(r.robot); fillItem(li, r); items.set(r.robot, li); return li; });
      list.replaceChildren(...lis);
    } else {
      for (const id of ids) fillItem(items.get(id), state.robots.get(id));
    }
    for (const [id, li] of items) li.classList.toggle("current", id === shownId);
    $("no-robots").hidden = state.robots.size > 0;
    $("robot-count").textContent = state.robots.size ? `(${state.robots.size})` : "";
    tick();
  }

  function renderQueue() {
    const q = queued();
    const lis = q.map((r, i) => {
      const li = document.createElement("li");
      li.dataset.robot = String(r.robot);
      li.dataset.request = String(r.request);
      if (i === 0) li.classList.add("head");
      if (r.robot === shownId) li.classList.add("current");
      const pos = document.createElement("span"); pos.className = "pos"; pos.textContent = ordinal(i + 1);
      const who = document.createElement("span"); who.className = "who"; who.textContent = `robot ${r.robot}`;
      const wait = document.createElement("span"); wait.className = "qwait";
      const why = document.createElement("span"); why.className = "why";
      why.textContent = [r.order !== null ? `order ${r.order}` : "", r.reason || "", r.gain ? `gain ${r.gain}` : ""]
        .filter(Boolean).join(" · ");
      li.append(pos, who, wait, why);
      li.addEventListener("click", () => showRobot(r.robot, "auto"));   // working through the queue
      return li;
    });
    $("queue").replaceChildren(...lis);
    $("no-queue").hidden = lis.length > 0;
    $("queue-rule").textContent = state.allocator_text ? `(${lis.length}; ${state.allocator_text})` : `(${lis.length})`;
  }

  function renderCounts() {
    const n = {};
    for (const r of state.robots.values()) n[r.phase] = (n[r.phase] || 0) + 1;
    const spans = (state.phases.length ? state.phases : Object.keys(n)).filter((p) => n[p]).map((p) => {
      const s = document.createElement("span"); s.dataset.phase = p;
      const c = document.createElement("i"); c.className = "chip";
      s.append(c, `${n[p]} ${phaseText(p)}`);
      return s;
    });
    $("counts").replaceChildren(...spans);
  }

  function renderReports() {
    const lis = state.reports.slice().reverse().map((rep) => {
      const li = document.createElement("li");
      li.dataset.robot = String(rep.robot);
      li.textContent = rep.text;
      return li;
    });
    $("reports").replaceChildren(...lis);
  }

  function tick() {
    if (!state) return;
    for (const [id, li] of items) {
      const r = state.robots.get(id);
      const span = li.querySelector(".wait");
      const s = r && r.waiting ? waitedS(r) : null;
      if (s === null) {
        if (span.textContent) { span.textContent = ""; delete span.dataset.waitingS; }
        continue;
      }
      span.textContent = `${Math.floor(s)} s`;
      span.dataset.waitingS = s.toFixed(1);
    }
    for (const li of $("queue").children) {
      const r = row(Number(li.dataset.robot));
      if (r && r.waiting) li.querySelector(".qwait").textContent = `${Math.floor(waitedS(r))} s`;
    }
    renderInfo();
  }

  function renderInfo() {
    const r = current();
    let info = "No robot needs help.";
    let hint = "";
    const drawn = Boolean(r && r.scene);
    if (r) {
      const s = waitedS(r);
      info = `${robotName(r)} · ${phaseText(r.phase)}` + (s === null ? "" : ` ${Math.floor(s)} s`);
      const pos = queued().findIndex((q) => q.robot === r.robot);
      if (pos >= 0) info += ` · ${ordinal(pos + 1)} in the queue`;
      if (r.reason) info += ` · ${r.reason}`;
      if (r.message) info += ` · ${r.message}`;
      if (!isWaiting(r)) {
        hint = [PHASE_HINT[r.phase] || "Not waiting for help.", r.last_action ? `Last action: ${r.last_action}.` : ""]
          .filter(Boolean).join(" ");
        const n = nextWaiting();
        if (n) hint += ` · robot ${n.robot} is waiting: press N or click it in the list`;
      }
      else if (!drawn) hint = `Loading robot ${r.robot}'s scene…`;
      else if (selected) hint = `Now click where ${selected.name} should go (Esc cancels).`;
      else hint = `Click an object to push, or the goal (${r.scene.goal}) to reach now.`;
    }
    $("info").textContent = info;
    $("hint").textContent = hint;
    $("cancel").disabled = !selected;
    const next = state ? nextWaiting() : null;
    $("next").disabled = !next;
    $("next").textContent = next ? `Next waiting: robot ${next.robot} (N)` : "Next waiting (N)";
    canvas.classList.toggle("idle", !(r && isWaiting(r)));
    canvas.dataset.robot = drawn ? String(r.robot) : "";
    canvas.dataset.selected = selected ? selected.name : "";
    canvas.dataset.ready = String(drawn && performance.now() - switchedAt >= GUARD_MS);
    const n = queued().length;
    document.title = n ? `(${n}) rtc operator console` : "rtc operator console";
  }

  // Fit the shown robot's extent into the space left in the window.
  function layout() {
    const r = current();
    const [xLo, xHi, yLo, yHi] = r && r.scene ? r.scene.extent : [0, 1, 0, 1];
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
    if (!r || !r.scene) return;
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
    if (!isWaiting(r)) { say(`robot ${r.robot} is not waiting for help`, "info"); return; }
    if (!r.scene) { say(`robot ${r.robot}'s scene is still loading`, "info"); return; }
    if (performance.now() - switchedAt < GUARD_MS) {
      say(`robot ${r.robot} just came up: look first, then click`, "info");
      return;
    }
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
  function showNext() { const n = state ? nextWaiting() : null; if (n) showRobot(n.robot, "auto"); }
  document.addEventListener("keydown", (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === "Escape") cancel();
    else if (e.key === "n" || e.key === "N") showNext();
  });
  $("cancel").addEventListener("click", cancel);
  $("next").addEventListener("click", showNext);
  window.addEventListener("resize", () => { if (state) { layout(); draw(); } });
  $("follow").addEventListener("change", () => {
    if (!state) return;
    const moved = follow();
    if (moved !== null) say(`robot ${moved} is next in the queue`, "info");
    render([], false);
  });
  setInterval(tick, 250);
  connect();
})();
