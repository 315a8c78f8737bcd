// Shared by the dashboard pages. Everything from the station is written as text
// (textContent, createElementNS): markup in a robot's data never becomes markup.
"use strict";
const lw = window.lw = window.lw || {};
lw.$ = id => document.getElementById(id);
lw.fmt = (v, d) => (v === null || v === undefined || !isFinite(v)) ? "–" : Number(v).toFixed(d);
lw.text = (id, value) => { const e = lw.$(id); if (e) e.textContent = value; };
lw.clock = s => (s === null || s === undefined) ? "–" :
  new Date(s * 1000).toISOString().replace("T", " ").slice(0, 19);
// a table body from rows of cells: [text, className?]
lw.rows = (id, rows) => {
  const body = lw.$(id);
  if (!body) return;
  body.replaceChildren(...rows.map(cells => {
    const tr = document.createElement("tr");
    for (const cell of cells) {
      const td = document.createElement("td");
      const [text, cls] = Array.isArray(cell) ? cell : [cell, ""];
      td.textContent = text === null || text === undefined ? "" : String(text);
      if (cls) td.className = cls;
      tr.appendChild(td);
    }
    return tr;
  }));
};
document.addEventListener("DOMContentLoaded", () => {
  const select = lw.$("robot");
  if (select) select.addEventListener("change", ev => {
    const url = new URL(location.href);
    url.searchParams.set("robot", ev.target.value);
    url.searchParams.delete("boot");
    location.href = url.toString();
  });
});
