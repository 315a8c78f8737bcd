"""HTML of the dashboard (no external assets: it must work on a field laptop with no network)."""

from __future__ import annotations

STYLE = """
body{font-family:system-ui,sans-serif;margin:0;background:#f4f5f7;color:#1d2330}
header{background:#1d2330;color:#fff;padding:.6em 1em;display:flex;gap:1em;align-items:center}
header a{color:#cfe3ff} header .grow{flex:1}
main{padding:1em;display:grid;grid-template-columns:repeat(auto-fill,minmax(230px,1fr));gap:.8em}
.card{background:#fff;border-radius:6px;padding:.7em .9em;box-shadow:0 1px 2px #0002}
.card h3{margin:0 0 .3em 0;font-size:.8em;color:#667}
.v{font-size:1.6em;font-variant-numeric:tabular-nums}.lim{color:#889;font-size:.85em}
.bar{height:6px;background:#e3e6ea;border-radius:3px;margin-top:.3em}
.bar>div{height:6px;border-radius:3px;background:#3a8}.hot>div{background:#d33}
.wide{grid-column:1/-1} table{border-collapse:collapse;width:100%;font-size:.85em}
td,th{padding:.2em .5em;border-bottom:1px solid #eee;text-align:left}
.bad{color:#c22}.ok{color:#282} form.inline{display:inline}
"""

LOGIN = """<!doctype html><html><head><meta charset="utf-8"><title>linewalk ground · login</title>
<style>{style}</style></head><body><header><b>linewalk ground station</b></header>
<main><div class="card"><h3>Log in</h3>{message}
<form method="post" action="/login">
<p><label>User <input name="user" id="user" autocomplete="username"></label></p>
<p><label>Password <input name="password" id="password" type="password"
 autocomplete="current-password"></label></p>
<p><button id="login" type="submit">Log in</button></p></form></div></main></body></html>"""

DASHBOARD = """<!doctype html><html><head><meta charset="utf-8"><title>linewalk · {robot}</title>
<style>{style}</style></head><body>
<header><b>linewalk</b><span>robot <select id="robot">{options}</select></span>
<span id="link">…</span><span class="grow"></span><a href="/history?robot={robot}">history</a>
<form class="inline" method="post" action="/logout"><button>log out</button></form></header>
<main>
 <div class="card"><h3>Front winding (est.)</h3><div class="v" id="wf">–</div>
  <div class="lim">limit <span id="wlim">–</span> °C</div><div class="bar" id="wfb"><div></div></div></div>
 <div class="card"><h3>Rear winding (est.)</h3><div class="v" id="wr">–</div>
  <div class="lim">limit <span id="wlim2">–</span> °C</div><div class="bar" id="wrb"><div></div></div></div>
 <div class="card"><h3>Front flange</h3><div class="v" id="ff">–</div>
  <div class="lim">limit <span id="flim">–</span> °C</div><div class="bar" id="ffb"><div></div></div></div>
 <div class="card"><h3>Rear flange</h3><div class="v" id="fr">–</div>
  <div class="lim">limit <span id="flim2">–</span> °C</div><div class="bar" id="frb"><div></div></div></div>
 <div class="card"><h3>ΔT front − rear</h3><div class="v" id="dt">–</div>
  <div class="lim">ΔT_max <span id="dtmax">–</span> K</div></div>
 <div class="card"><h3>Mode · safety</h3><div class="v" id="mode">–</div>
  <div class="lim" id="safety">–</div><div class="lim" id="binding"></div></div>
 <div class="card"><h3>λ front share · u rear duty</h3><div class="v"><span id="lambda">–</span> ·
  <span id="u">–</span></div><div class="lim" id="servoshare"></div></div>
 <div class="card"><h3>Speed</h3><div class="v" id="speed">–</div></div>
 <div class="card"><h3>State of charge</h3><div class="v" id="soc">–</div>
  <div class="lim" id="vbat"></div></div>
 <div class="card"><h3>Telemetry</h3><div class="lim">t = <span id="time">–</span> s ·
  seq <span id="seq">–</span> · latency <span id="latency">–</span> s</div>
  <div class="lim">stored <span id="stored">–</span> · duplicates <span id="dups">–</span> ·
  rejected <span id="rejected">–</span> · dropped on robot <span id="dropped">–</span></div></div>
 <div class="card wide"><h3>Position on the line · <span id="pos">–</span></h3>
  <svg id="profile" viewBox="0 0 1000 220" width="100%" height="220" preserveAspectRatio="none">
  <polyline id="wire" fill="none" stroke="#678" stroke-width="2" points=""/>
  <g id="towers"></g><circle id="robotdot" r="7" fill="#d33" cx="-20" cy="-20"/></svg></div>
 <div class="card wide"><h3>Commands</h3>
  <button id="cmd-stop">Stop</button> <button id="cmd-resume">Resume</button>
  <label>ΔT_max <input id="dtmax-in" size="4" value="8"> K</label>
  <button id="cmd-dt">Set ΔT_max</button> <span id="cmdmsg" class="lim"></span></div>
 <div class="card wide"><h3>Alarms</h3><table><thead><tr><th>t [s]</th><th>alarm</th>
  <th>reason</th><th>position [m]</th></tr></thead><tbody id="alarms"></tbody></table></div>
</main>
<script>
const ROBOT = {robot_json}, CSRF = {csrf_json};
const lw = window.lw = {{updates: 0, lastLatencyS: null, last: null}};
const $ = id => document.getElementById(id);
const fmt = (v, d) => (v === null || v === undefined) ? "–" : Number(v).toFixed(d);
function bar(id, v, lim) {{
  const b = $(id); if (v === null || !lim) return;
  const f = Math.max(0, Math.min(1, v / lim));
  b.firstElementChild.style.width = (100 * f) + "%"; b.className = "bar" + (f >= 0.9 ? " hot" : "");
}}
let profile = null, xr = null, yr = null;
function sx(x) {{ return 20 + 960 * (x - xr[0]) / (xr[1] - xr[0] || 1); }}
function sy(y) {{ return 200 - 180 * (y - yr[0]) / (yr[1] - yr[0] || 1); }}
function drawProfile(p) {{
  profile = p; const xs = p.horizontal_chainage_m, ys = p.elevation_m;
  xr = [Math.min(...xs), Math.max(...xs)]; yr = [Math.min(...ys), Math.max(...ys)];
  $("wire").setAttribute("points", xs.map((x, i) => sx(x) + "," + sy(ys[i])).join(" "));
  $("towers").innerHTML = p.tower_horizontal_chainage_m.map((x, i) =>
    `<line x1="${{sx(x)}}" x2="${{sx(x)}}" y1="10" y2="210" stroke="#ccd"/>` +
    `<text x="${{sx(x) + (i === xs.length - 1 || x >= xr[1] - 1 ? -3 : 3)}}" y="20" font-size="12" ` +
    `text-anchor="${{x >= xr[1] - 1 ? "end" : "start"}}" fill="#889">#${{p.tower_ids[i]}}</text>`).join("");
}}
function render(s) {{
  if (s.profile && !profile) drawProfile(s.profile);
  $("link").textContent = s.online === null ? "no status" : (s.online ? "online" : "offline");
  $("link").className = s.online ? "ok" : "bad";
  $("stored").textContent = s.stats.stored; $("dups").textContent = s.stats.duplicates;
  $("rejected").textContent = s.stats.rejected;
  const t = s.telemetry;
  if (t) {{
    $("wf").textContent = fmt(t.estimated_winding_temperature_front_c, 1) + " °C";
    $("wr").textContent = fmt(t.estimated_winding_temperature_rear_c, 1) + " °C";
    $("ff").textContent = fmt(t.measured_flange_temperature_front_c, 1) + " °C";
    $("fr").textContent = fmt(t.measured_flange_temperature_rear_c, 1) + " °C";
    $("wlim").textContent = $("wlim2").textContent = fmt(t.winding_stop_c, 0);
    $("flim").textContent = $("flim2").textContent = fmt(t.flange_stop_c, 0);
    bar("wfb", t.estimated_winding_temperature_front_c, t.winding_stop_c);
    bar("wrb", t.estimated_winding_temperature_rear_c, t.winding_stop_c);
    bar("ffb", t.measured_flange_temperature_front_c, t.flange_stop_c);
    bar("frb", t.measured_flange_temperature_rear_c, t.flange_stop_c);
    $("dt").textContent = fmt(t.winding_temperature_difference_k, 1) + " K";
    $("dtmax").textContent = fmt(t.temperature_difference_limit_k, 1);
    $("mode").textContent = t.mode; $("safety").textContent = "safety: " + t.safety;
    $("safety").className = "lim" + (t.safety === "run" ? "" : " bad");
    $("binding").textContent = t.binding ? "binding: " + t.binding : "";
    $("lambda").textContent = fmt(t.front_share, 2); $("u").textContent = fmt(t.rear_duty, 2);
    $("servoshare").textContent = (t.servo_front_share === null || t.servo_front_share === undefined)
      ? "" : "servo: front share of the driving force " + fmt(t.servo_front_share, 2);
    $("speed").textContent = fmt(t.speed_m_per_s, 2) + " m/s";
    $("soc").textContent = fmt(100 * t.state_of_charge, 1) + " %";
    $("vbat").textContent = fmt(t.battery_voltage_v, 1) + " V";
    $("time").textContent = fmt(t.time_s, 1); $("seq").textContent = t.sequence;
    $("dropped").textContent = t.dropped_record_count;
    $("pos").textContent = fmt(t.position_m, 1) + " m along the wire, span " + t.span_index;
    if (profile) {{ $("robotdot").setAttribute("cx", sx(t.horizontal_chainage_m));
                   $("robotdot").setAttribute("cy", sy(t.elevation_m)); }}
  }}
  $("alarms").innerHTML = s.alarms.map(a => `<tr><td>${{fmt(a.time_s, 1)}}</td><td>${{esc(a.alarm)}}</td>` +
    `<td>${{esc(a.reason)}}</td><td>${{fmt(a.position_m, 1)}}</td></tr>`).join("");
  if (t) {{
    const lat = Date.now() / 1000 - t.wall_time_unix_s;
    $("latency").textContent = lat.toFixed(3);
    requestAnimationFrame(() => {{ lw.lastLatencyS = Date.now() / 1000 - t.wall_time_unix_s;
      lw.last = t; lw.updates += 1; }});
  }}
}}
function esc(s) {{ return String(s).replace(/[&<>"]/g, c => ({{"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"}})[c]); }}
function connect() {{
  const es = new EventSource("/api/stream?robot=" + encodeURIComponent(ROBOT));
  es.onmessage = ev => render(JSON.parse(ev.data));
  es.onerror = () => {{ $("link").textContent = "ground link lost, retrying"; }};
}}
async function command(body) {{
  const r = await fetch("/api/command", {{method: "POST", headers: {{"Content-Type":
    "application/json", "X-Linewalk-Csrf": CSRF}}, body: JSON.stringify(body)}});
  $("cmdmsg").textContent = (await r.json()).message;
}}
$("cmd-stop").onclick = () => command({{robot_id: ROBOT, command: "stop"}});
$("cmd-resume").onclick = () => command({{robot_id: ROBOT, command: "resume"}});
$("cmd-dt").onclick = () => command({{robot_id: ROBOT, command: "set_temperature_difference_limit",
  temperature_difference_limit_k: Number($("dtmax-in").value)}});
$("robot").onchange = ev => {{ location.search = "?robot=" + encodeURIComponent(ev.target.value); }};
connect();
</script></body></html>"""

HISTORY = """<!doctype html><html><head><meta charset="utf-8"><title>linewalk · history</title>
<style>{style}</style></head><body><header><b>linewalk</b><a href="/?robot={robot}">live</a>
<span>history of {robot}</span><span class="grow"></span>
<a id="csv" href="/api/history.csv?robot={robot}{boot_q}">export CSV</a></header>
<main><div class="card wide"><h3>Boots</h3>{boots}</div>
<div class="card wide"><h3>Alarms</h3><table><thead><tr><th>t [s]</th><th>alarm</th><th>reason</th>
<th>position [m]</th></tr></thead><tbody>{alarms}</tbody></table></div>
<div class="card wide"><h3>Telemetry (last {limit})</h3><table id="history"><thead><tr>{head}</tr>
</thead><tbody>{rows}</tbody></table></div></main></body></html>"""
