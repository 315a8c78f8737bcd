// The live dashboard: state over Server-Sent Events, age and staleness ticking on the page's
// own clock (corrected to the station's), the line profile as SVG, confirmed commands.
"use strict";
(() => {
const { $, fmt, text, clock, rows } = lw;
const ROBOT = document.body.dataset.robot, CSRF = document.body.dataset.csrf;
const TICK_MS = 200;
const state = { snap: null, offsetS: 0, streamOpen: false, profileFor: null, staleTimer: 0 };
lw.updates = 0; lw.lastLatencyS = null; lw.last = null; lw.state = state;
const serverNow = () => Date.now() / 1000 + state.offsetS;
const ago = s => s < 90 ? `${s.toFixed(1)} s ago` : `${(s / 60).toFixed(0)} min ago`;

function bar(id, v, lim) {
  const b = $(id);
  if (v === null || v === undefined || !lim) return;
  const f = Math.max(0, Math.min(1, v / lim));
  b.firstElementChild.style.width = (100 * f) + "%";
  b.className = "bar" + (f >= 0.9 ? " hot" : "");
}

let xr = [0, 1], yr = [0, 1];
const sx = x => 20 + 960 * (x - xr[0]) / (xr[1] - xr[0] || 1);
const sy = y => 200 - 180 * (y - yr[0]) / (yr[1] - yr[0] || 1);
const SVG = "http://www.w3.org/2000/svg";
function svg(name, attrs, content) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (content !== undefined) e.textContent = content;
  return e;
}
function drawProfile(p) {
  const xs = p.horizontal_chainage_m, ys = p.elevation_m;
  if (!xs.length) return;
  xr = [Math.min(...xs), Math.max(...xs)]; yr = [Math.min(...ys), Math.max(...ys)];
  $("wire").setAttribute("points", xs.map((x, i) => sx(x) + "," + sy(ys[i])).join(" "));
  const towers = p.tower_horizontal_chainage_m.map((x, i) => {
    const g = svg("g", {});
    const end = x >= xr[1] - 1;
    g.appendChild(svg("line", { x1: sx(x), x2: sx(x), y1: 10, y2: 210 }));
    g.appendChild(svg("text", { x: sx(x) + (end ? -3 : 3), y: 20,
                                "text-anchor": end ? "end" : "start" }, "#" + p.tower_ids[i]));
    return g;
  });
  $("towers").replaceChildren(...towers);
  text("mission", p.mission);
}

function linkState(s) {
  if (!state.streamOpen) return ["no live data", "bad"];
  const now = serverNow();
  if (!s.broker.connected) return ["offline", "bad"];
  if (s.robot_link && s.robot_link.online === false) return ["offline", "bad"];
  const t = s.telemetry;
  if (!t) return ["no data", "warn"];
  if (now - t.received_unix_s > s.stale_after_s) return ["stale", "warn"];
  return ["online", "ok"];
}
function linkDetail(s) {
  const now = serverNow();
  const parts = [];
  if (!state.streamOpen) parts.push("ground station unreachable from this page");
  parts.push(s.broker.connected ? "ground ↔ broker: up" :
    `ground ↔ broker: LOST ${ago(now - s.broker.since_unix_s)}` +
    (s.broker.reason ? ` (${s.broker.reason})` : ""));
  const r = s.robot_link;
  parts.push(r === null ? "robot: no status yet" : r.online ? "robot: online" :
    `robot: OFFLINE (broker's last will or its goodbye) ${ago(now - r.received_unix_s)}`);
  return parts.join(" · ");
}

function tick() {
  const s = state.snap;
  if (!s) return;
  const [label, cls] = linkState(s);
  const link = $("link");
  link.textContent = label; link.className = "badge " + cls;
  text("link-detail", linkDetail(s));
  const t = s.telemetry;
  if (t) {
    const age = serverNow() - t.received_unix_s;
    text("age", age < 100 ? age.toFixed(1) + " s ago" : ago(age));
    const stale = label !== "online";
    for (const e of document.querySelectorAll(".v")) e.classList.toggle("stale", stale);
  }
}

function render(s) {
  state.snap = s;
  state.offsetS = s.server_unix_s - Date.now() / 1000;
  // the stream sends the profile only when it is new (first message, robot started later, new mission)
  if (s.profile) { drawProfile(s.profile); state.profileFor = s.robot_id; }
  text("stored", s.stats.stored); text("dups", s.stats.duplicates); text("rejected", s.stats.rejected);
  const t = s.telemetry;
  if (t) {
    text("wf", fmt(t.estimated_winding_temperature_front_c, 1) + " °C");
    text("wr", fmt(t.estimated_winding_temperature_rear_c, 1) + " °C");
    text("ff", fmt(t.measured_flange_temperature_front_c, 1) + " °C");
    text("fr", fmt(t.measured_flange_temperature_rear_c, 1) + " °C");
    text("wlim", fmt(t.winding_stop_c, 0)); text("wlim2", fmt(t.winding_stop_c, 0));
    text("flim", fmt(t.flange_stop_c, 0)); text("flim2", fmt(t.flange_stop_c, 0));
    bar("wfb", t.estimated_winding_temperature_front_c, t.winding_stop_c);
    bar("wrb", t.estimated_winding_temperature_rear_c, t.winding_stop_c);
    bar("ffb", t.measured_flange_temperature_front_c, t.flange_stop_c);
    bar("frb", t.measured_flange_temperature_rear_c, t.flange_stop_c);
    text("dt", fmt(t.winding_temperature_difference_k, 1) + " K");
    text("dtmax", fmt(t.temperature_difference_limit_k, 1));
    text("mode", t.mode); text("safety", "safety: " + t.safety);
    $("safety").className = "lim" + (t.safety === "run" ? "" : " bad");
    text("binding", t.binding ? "binding: " + t.binding : "");
    text("lambda", fmt(t.front_share, 2)); text("u", fmt(t.rear_duty, 2));
    text("servoshare", (t.servo_front_share === null || t.servo_front_share === undefined)
      ? "" : "servo: front share of the driving force " + fmt(t.servo_front_share, 2));
    text("speed", fmt(t.speed_m_per_s, 2) + " m/s");
    text("soc", fmt(100 * t.state_of_charge, 1) + " %");
    text("vbat", fmt(t.battery_voltage_v, 1) + " V");
    text("time", fmt(t.time_s, 1)); text("seq", t.sequence);
    text("latency", fmt(t.received_unix_s - t.wall_time_unix_s, 3));
    text("dropped", t.dropped_record_count);
    text("pos", fmt(t.position_m, 1) + " m along the wire, span " + t.span_index);
    if (s.profile || state.profileFor) {
      $("robotdot").setAttribute("cx", sx(t.horizontal_chainage_m));
      $("robotdot").setAttribute("cy", sy(t.elevation_m));
    }
  }
  rows("alarms", s.alarms.map(a => [fmt(a.time_s, 1), a.alarm, a.reason, fmt(a.position_m, 1)]));
  rows("station-alarms", (s.station_alarms || []).map(a => [clock(a.time_unix_s), a.alarm, a.reason]));
  const now = serverNow();
  rows("commands", s.commands.map(c => {
    const what = c.command + (c.temperature_difference_limit_k === null ? "" :
      ` ${fmt(c.temperature_difference_limit_k, 1)} K`);
    let answer = c.outcome;
    if (c.outcome === "sent" && c.expires_unix_s !== null && now > c.expires_unix_s + 5)
      answer = "no answer (expired)";
    else if (c.outcome === "sent") answer = "sent, awaiting the robot";
    return [clock(c.sent_unix_s), `${c.user} (${c.source})`, what,
            [answer, "outcome-" + c.outcome], c.reason];
  }));
  tick();
  if (t) {
    // mark the data stale the moment it is three periods old, not at the next tick
    clearTimeout(state.staleTimer);
    const left = s.stale_after_s - (serverNow() - t.received_unix_s);
    state.staleTimer = setTimeout(tick, Math.max(0, left * 1000) + 5);
    requestAnimationFrame(() => {
      lw.lastLatencyS = Date.now() / 1000 - t.wall_time_unix_s;
      lw.last = t; lw.updates += 1;
    });
  }
}

function connect() {
  const es = new EventSource("/api/stream?robot=" + encodeURIComponent(ROBOT));
  es.onopen = () => { state.streamOpen = true; tick(); };
  es.onmessage = ev => { state.streamOpen = true; render(JSON.parse(ev.data)); };
  es.addEventListener("ended", () => { es.close(); location.href = "/login"; });
  es.onerror = () => { state.streamOpen = false; tick(); };
}

async function command(body) {
  text("cmdmsg", "sending…");
  try {
    const r = await fetch("/api/command", { method: "POST", credentials: "same-origin",
      headers: { "Content-Type": "application/json", "X-Linewalk-Csrf": CSRF },
      body: JSON.stringify(body) });
    text("cmdmsg", (await r.json()).message);
  } catch (error) {
    text("cmdmsg", "not sent: " + error);
  }
}
let pending = null;
function ask(question, body) {
  pending = body;
  text("confirm-text", question + " ");
  $("confirm").classList.remove("hidden");
}
function answer(yes) {
  $("confirm").classList.add("hidden");
  if (yes && pending) command({ ...pending, confirmed: true });
  pending = null;
}
if ($("command-card")) {
  $("cmd-stop").addEventListener("click", () =>
    command({ robot_id: ROBOT, command: "stop" }));
  $("cmd-resume").addEventListener("click", () =>
    ask(`Resume ${ROBOT}? It will move off.`, { robot_id: ROBOT, command: "resume" }));
  $("cmd-dt").addEventListener("click", () => {
    const raw = $("dtmax-in").value, value = Number(raw);
    ask(`Set ΔT_max of ${ROBOT} to ${raw} K?`, { robot_id: ROBOT,
      command: "set_temperature_difference_limit",
      temperature_difference_limit_k: raw === "" || !isFinite(value) ? raw : value });
  });
  $("confirm-yes").addEventListener("click", () => answer(true));
  $("confirm-no").addEventListener("click", () => answer(false));
}
connect();
setInterval(tick, TICK_MS);
})();
