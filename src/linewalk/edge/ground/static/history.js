// The history page: uPlot charts over wall-clock time with the alarms marked, zoom synced
// across the charts (drag to zoom, double-click to zoom out).
"use strict";
(async () => {
const { $, fmt, text, clock, rows } = lw;
const ROBOT = document.body.dataset.robot, BOOT = document.body.dataset.boot;
const COLORS = ["#c0392b", "#2471a3", "#e67e22", "#17a589", "#7d3c98", "#616a6b"];
const ORDER = ["temperatures", "difference", "controls", "speed", "charge"];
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
text("history-status", `${data.time_unix_s.length} telemetry records, ${data.alarms.length} alarms` +
  (data.time_unix_s.length ? ` from ${clock(data.time_unix_s[0])} to ` +
   `${clock(data.time_unix_s[data.time_unix_s.length - 1])} UTC` : ""));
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
