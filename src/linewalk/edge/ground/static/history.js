// The history page: uPlot charts over wall-clock time with the alarms marked, zoom synced
// across the charts (drag to zoom, double-click to zoom out).
"use strict";
(async () => {
const { $, fmt, text, clock, rows } = lw;
const ROBOT = document.body.dataset.robot, BOOT = document.body.dataset.boot;
const COLORS = ["#c0392b", "#2471a3", "#e67e22", "#17a589", "#7d3c98", "#616a6b"];
const ORDER = ["temperatures", "difference", "controls", "speed", "charge"];
// what the page says it shows: the records stored, the points charted of them (sampled
// evenly, the newest included) and the alarms listed
const historyStatus = d => {
  const shown = d.time_unix_s.length, stored = d.telemetry_stored;
  const points = shown === stored ? `${stored} telemetry records` :
    `${stored} telemetry records stored, ${shown} of them charted (evenly spaced, the newest included)`;
  const alarms = d.alarms.length === d.alarms_stored ? `${d.alarms_stored} alarms` :
    `${d.alarms_stored} alarms, the last ${d.alarms.length} listed`;
  return `${points}, ${alarms}` + (shown ? ` from ${clock(d.time_unix_s[0])} to ` +
    `${clock(d.time_unix_s[shown - 1])} UTC` : "");
};
const url = "/api/history.json?robot=" + encodeURIComponent(ROBOT) +
  (BOOT ? "&boot=" + encodeURIComponent(BOOT) : "");
let data;
try {
  const response = await fetch(url, { credentials: "same-origin" });
  if (!response.ok) throw new Error("HTTP " + response.status);
  data = await response.json();
} catch (error) {
  text("history-status", "could not load the history: " + error);
  return;
}
text("history-status", historyStatus(data));
rows("alarms", data.alarms.map(a => [clock(a.time_unix_s), a.alarm, a.reason,
                                     fmt(a.position_m, 1)]));
const markAlarms = {
  hooks: { draw: [u => {
    const ctx = u.ctx, { left, top, width, height } = u.bbox;
    ctx.save(); ctx.strokeStyle = "#d33"; ctx.lineWidth = Math.max(1, devicePixelRatio);
    ctx.setLineDash([4, 3]);
    for (const a of data.alarms) {
      const x = u.valToPos(a.time_unix_s, "x", true);
      if (x < left || x > left + width) continue;
      ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
    }
    ctx.restore();
  }] },
};
const plots = [];
let syncing = false;
const followZoom = (u, key) => {
  if (key !== "x" || syncing) return;
  syncing = true;
  for (const other of plots) if (other !== u)
    other.setScale("x", { min: u.scales.x.min, max: u.scales.x.max });
  syncing = false;
};
const cursorSync = uPlot.sync("linewalk-history");
for (const chart of ORDER) {
  const names = Object.keys(data.charts).filter(n => data.charts[n] === chart);
  const el = $("chart-" + chart);
  const width = Math.max(300, el.clientWidth || 900);
  const opts = {
    width, height: 220,
    cursor: { sync: { key: cursorSync.key } },
    scales: { x: { time: true } },
    series: [{ label: "time (UTC)", value: (u, v) => v === null ? "–" : clock(v) },
             ...names.map((n, i) => ({ label: data.labels[n], stroke: COLORS[i % COLORS.length],
                                       width: 1.5, spanGaps: false }))],
    axes: [{}, { size: 60 }],
    plugins: [markAlarms],
    hooks: { setScale: [followZoom] },
  };
  plots.push(new uPlot(opts, [data.time_unix_s, ...names.map(n => data.series[n])], el));
}
lw.charts = plots;
lw.historyReady = true;
})();
