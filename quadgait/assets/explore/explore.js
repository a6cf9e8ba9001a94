// quadgait explore: the page's script. It reads the JSON blocks that quadgait.explorer.page writes into
// the page (qg-data: the map; qg-rows, qg-cards, qg-diagrams, qg-gifs: read on the first click or filter)
// and draws them with the bundled plotly.js. No network: with --serve it asks its own server only.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const blobs = {};
  function blob(id) {
    if (!(id in blobs)) {
      const el = $(id);
      blobs[id] = el && el.textContent.trim() ? JSON.parse(el.textContent) : null;
    }
    return blobs[id];
  }
  const D = blob("qg-data");
  const SERVE = window.QG_SERVE === true;
  const API = {};

  // --- tables: columnar {n, columns: {name: {t, v, levels}}, cell} -------------------------------------
  class Table {
    constructor(json) {
      this.n = json.n;
      this.cols = json.columns;
      this.cell = json.cell;
      this.names = Object.keys(json.columns);
    }
    has(name) { return name in this.cols; }
    get(name, i) {
      const c = this.cols[name];
      if (!c) return undefined;
      if (c.t === "const") return c.v;
      const v = c.v[i];
      return c.t === "str" ? c.levels[v] : v;
    }
    rowsOfCell(cell) {
      const out = [];
      for (let i = 0; i < this.n; i++) if (this.cell[i] === cell) out.push(i);
      return out;
    }
  }
  let ROWS = null;
  let CARDS = null;
  const rows = () => ROWS || (ROWS = new Table(blob("qg-rows")));
  const cards = () => CARDS || (CARDS = blob("qg-cards") ? new Table(blob("qg-cards")) : rows());
  const diagramsOf = () => blob("qg-diagrams") || {};
  const gifsOf = () => blob("qg-gifs") || {};

  // --- formatting ---------------------------------------------------------------------------------------
  const finite = (v) => v !== null && v !== undefined && v !== "" && isFinite(v);
  const fmt = (v, d = 2) => (finite(v) ? Number(v).toFixed(d) : "n/a");
  const circ = (p) => (finite(p) ? (Math.round(Number(p) * 100) / 100) % 1 : null); // 0.998 shows as 0.00
  const g4 = (v) => (finite(v) ? String(Number(Number(v).toPrecision(4))) : String(v));
  const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c]));
  const luminance = (hex) => {
    const h = hex.replace("#", "");
    const [r, g, b] = [0, 2, 4].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);
    return 0.299 * r + 0.587 * g + 0.114 * b;
  };
  const textColor = (hex) => (luminance(hex) > 0.5 ? "black" : "white");
  const SOURCE_NAME = {footfall: "footfall gait", cpg: "CPG (neural) gait"};
  const OTHER = {footfall: "CPG", cpg: "footfall"};

  function header() {
    const kindText = {sweep: "sweep", atlas: "gait atlas", ramp: "speed ramps"}[D.kind];
    const what = {sweep: "sets", atlas: "filled cells", ramp: "windows"}[D.kind];
    $("qg-title").textContent = `quadgait explore: ${D.name}`;
    const bits = [`${kindText}, ${D.n_rows} ${what}`, `engine ${D.engine}`];
    if (D.duration) bits.push(`${g4(D.duration)} s simulated, last ${g4(D.window)} s analysed`);
    if (D.quadgait) bits.push(`quadgait ${D.quadgait}`);
    $("qg-subtitle").textContent = bits.join(" · ") + ` · ${D.run_dir}`;
    $("qg-notes").innerHTML = (D.notes || []).map((n) => `<p class="note">${esc(n)}</p>`).join("");
  }

  // --- the legend and marks shared by the maps ------------------------------------------------------------
  function legendTraces(gaits) {
    return gaits.map((g) => ({
      type: "scatter", mode: "markers", x: [null], y: [null], name: g, showlegend: true, hoverinfo: "skip",
      legendgroup: "gaits", legendgrouptitle: {text: "gait"},
      marker: {symbol: "square", size: 13, color: D.colors[g], line: {color: "#4d4d4d", width: 0.5}},
    }));
  }
  function grid(ny, nx, fill) {
    return Array.from({length: ny}, () => new Array(nx).fill(fill));
  }
  function axisLayout(A, cells) {
    const e = A.edges;
    const lay = {title: {text: A.label, font: {size: 12}}, showgrid: false, zeroline: false, ticks: "outside",
      showline: true, linecolor: "#444", mirror: true, type: A.log ? "log" : "linear"};
    let lo = e[0], hi = e[e.length - 1];
    if (!cells && A.values.length > 1) { // points: the value range with a 3 % margin
      const p = A.positions, a = p[0], b = p[p.length - 1];
      if (A.log) { const pad = Math.pow(b / a, 0.03); lo = a / pad; hi = b * pad; }
      else { const pad = 0.03 * (b - a); lo = a - pad; hi = b + pad; }
    }
    lay.range = A.log ? [Math.log10(lo), Math.log10(hi)] : [lo, hi];
    if (A.explicit_ticks) {
      lay.tickvals = A.positions;
      lay.ticktext = A.text;
      lay.tickmode = "array";
    }
    return lay;
  }
  function rotate(A) {
    return A.values.length > 6 || Math.max(...A.text.map((t) => t.length)) > 8;
  }
  function corner(A, idx, side) { // a cell's corner as the PNG draws its marks (geometric on a log axis)
    const lo = A.edges[idx], hi = A.edges[idx + 1], f = 0.5 + side * 0.32;
    return A.log ? lo * Math.pow(hi / lo, f) : lo + f * (hi - lo);
  }
  function titleText(main, notes) {
    return main + (notes.length ? "<br><span style='font-size:11px'>" + notes.map(esc).join("<br>") + "</span>" : "");
  }

  // --- hover summaries -------------------------------------------------------------------------------------
  function cellHover(k, s) {
    const M = D.map, C = M.cells, S = M.sources[s];
    const place = M.mode === "heatmap"
      ? `${esc(M.x.short)} = ${esc(M.x.text[C.ix[k]])}, ${esc(M.y.short)} = ${esc(M.y.text[C.iy[k]])}`
      : `${esc(M.x.short)} = ${esc(M.x.text[C.ix[k]])}`;
    const lines = [`<b>${place}</b>`];
    const n = C.n[k];
    for (const src of Object.keys(M.sources)) {
      const T = M.sources[src], gi = T.gait[k];
      const agree = Math.round((T.agreement[k] || 0) * n);
      lines.push(`${SOURCE_NAME[src]}: <b>${gi >= 0 ? esc(T.gaits[gi]) : "n/a"}</b> (${agree} of ${n} set${n === 1 ? "" : "s"} ${agree === 1 ? "shows" : "show"} it)`);
    }
    const sd = finite(C.speed_sd[k]) ? ` ± ${fmt(C.speed_sd[k])}` : "";
    lines.push(`speed ${fmt(C.speed[k])}${sd} m/s, Froude ${fmt(C.froude[k])}`);
    if (C.phase && C.phase[k]) {
      const ph = C.phase[k].map((p) => fmt(circ(p))).join(" ");
      const cp = C.cpg_phase && C.cpg_phase[k] ? ` (CPG ${C.cpg_phase[k].map((p) => fmt(circ(p))).join(" ")})` : "";
      lines.push(`phases LH RF RH: ${ph}${cp}`);
    }
    if (C.duty && C.duty[k]) lines.push(`duty LF LH RF RH: ${C.duty[k].map((d) => fmt(d)).join(" ")}`);
    const marks = [];
    if (S.differs[k]) marks.push(`${OTHER[s]} gait differs`);
    if (S.flagged[k]) marks.push("feet stutter / scuff");
    lines.push(`quality: ${esc(C.quality ? C.quality[k] || "n/a" : "n/a")}${marks.length ? "; " + marks.join(", ") : ""}`);
    if (n > 1 && C.rep[k] >= 0) lines.push("<i>phases, duty, quality: the cell's first set of its gait</i>");
    lines.push("<i>click: the cell's sets</i>");
    return lines.join("<br>");
  }

  // --- maps ----------------------------------------------------------------------------------------------
  const plots = []; // {div, kind, overlay (trace index) | markers (trace index), source}
  const cellIndex = {}; // cell id -> position in D.map.cells arrays

  function heatmapPlot(div, s) {
    const M = D.map, S = M.sources[s], X = M.x, Y = M.y, C = M.cells;
    const nx = X.values.length, ny = Y.values.length, K = S.gaits.length;
    const traces = [];
    const cellsTrace = {meta: {role: "cells"}, hovertemplate: "%{text}<extra></extra>",
      hoverlabel: {align: "left", bgcolor: "white", font: {size: 12, color: "black"}}};
    if (S.scatter) {
      Object.assign(cellsTrace, {type: "scatter", mode: "markers", showlegend: false,
        x: C.ix.map((i) => X.positions[i]), y: C.iy.map((i) => Y.positions[i]), customdata: C.id,
        text: C.id.map((_, k) => cellHover(k, s)),
        marker: {color: S.gait.map((g) => (g >= 0 ? D.colors[S.gaits[g]] : "#ffffff")),
          size: Math.min(14, Math.max(5, 240 / Math.sqrt(Math.max(C.id.length, 1))))}});
      traces.push(cellsTrace);
    } else {
      const z = grid(ny, nx, null), text = grid(ny, nx, null);
      C.id.forEach((_, k) => { z[C.iy[k]][C.ix[k]] = S.gait[k] >= 0 ? S.gait[k] : null; text[C.iy[k]][C.ix[k]] = cellHover(k, s); });
      const scale = K ? S.gaits.flatMap((g, i) => [[i / K, D.colors[g]], [(i + 1) / K, D.colors[g]]]) : [[0, "#fff"], [1, "#fff"]];
      const lines = nx <= 30 && ny <= 30;
      Object.assign(cellsTrace, {type: "heatmap", x: X.edges, y: Y.edges, z, text, colorscale: scale, zmin: -0.5,
        zmax: Math.max(K, 1) - 0.5, showscale: false, hoverongaps: false, xgap: lines ? 1 : 0, ygap: lines ? 1 : 0});
      traces.push(cellsTrace);
      if (S.numbers) {
        const ks = C.id.map((_, k) => k).filter((k) => finite(C.speed[k]));
        traces.push({type: "scatter", mode: "text", hoverinfo: "skip", showlegend: false,
          x: ks.map((k) => X.positions[C.ix[k]]), y: ks.map((k) => Y.positions[C.iy[k]]),
          text: ks.map((k) => fmt(C.speed[k])),
          textfont: {size: nx > 8 || ny > 8 ? 10 : 12, color: ks.map((k) => textColor(D.colors[S.gaits[S.gait[k]]] || "#ffffff"))}});
      } else if (S.contours) { // matplotlib's lines (computed in Python), labelled as clabel labels them
        const Q = S.contours;
        traces.push({type: "scatter", mode: "lines", x: Q.x, y: Q.y, hoverinfo: "skip", showlegend: false,
          connectgaps: false, line: {color: "black", width: 1}});
        traces.push({type: "scatter", mode: "text", hoverinfo: "skip", showlegend: false, x: Q.labels.map((l) => l.x),
          y: Q.labels.map((l) => l.y), text: Q.labels.map((l) => l.text), textfont: {size: 10, color: "black"}});
      }
    }
    // The filter's veil: white over the cells with no matching row.
    const overlay = traces.length;
    traces.push({type: "heatmap", x: X.edges, y: Y.edges, z: grid(ny, nx, null), hoverinfo: "skip", showscale: false,
      colorscale: [[0, "rgba(255,255,255,0.8)"], [1, "rgba(255,255,255,0.8)"]], zmin: 0, zmax: 1, visible: !S.scatter});
    traces.push(...legendTraces(S.gaits));
    const size = Math.max(6, Math.min(12, 200 / Math.max(nx, ny)));
    const marks = [["differs", -1, {symbol: "x-thin", size, line: {width: 1.6, color: "black"}, color: "black"}, `${OTHER[s]} gait differs`],
      ["flagged", 1, {symbol: "triangle-down", size, color: D.mark_color}, "feet stutter / scuff"]];
    // Many marks are drawn by markPaths as one SVG path of each kind over the plot (a plotly marker per cell is
    // a DOM node of its own: 4,600 of them took 0.2 s to draw); few as plotly markers.
    const many = C.id.length > 600;
    const paths = [];
    for (const [kind, side, marker, name] of S.scatter ? [] : marks) { // (points get no marks, as in the PNG)
      const ks = C.id.map((_, k) => k).filter((k) => S[kind][k]);
      if (!ks.length) continue;
      const x = ks.map((k) => corner(X, C.ix[k], side)), y = ks.map((k) => corner(Y, C.iy[k], 1));
      if (many) {
        paths.push({kind, x, y, size});
        traces.push({type: "scatter", mode: "markers", name, x: [null], y: [null], marker, legendgroup: "marks", hoverinfo: "skip"});
      } else {
        traces.push({type: "scatter", mode: "markers", name, hoverinfo: "skip", marker, legendgroup: "marks", x, y});
      }
    }
    const xa = axisLayout(X, !S.scatter), ya = axisLayout(Y, !S.scatter);
    if (rotate(X) && X.explicit_ticks) xa.tickangle = -45;
    const layout = baseLayout(titleText(S.title, S.notes), S.notes.length);
    layout.xaxis = xa;
    layout.yaxis = ya;
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false});
    if (paths.length) { markPaths(div, paths); div.on("plotly_afterplot", () => markPaths(div, paths)); }
    div.on("plotly_click", (ev) => {
      const p = ev.points.find((q) => q.data.meta && q.data.meta.role === "cells");
      if (!p) return;
      const id = S.scatter ? p.customdata : p.pointIndex[0] * nx + p.pointIndex[1];
      if (id in cellIndex) showCell(id);
    });
    plots.push({div, kind: "grid", overlay, nx, ny, source: s});
  }

  // Marks as one SVG path per kind, in the plot's own pixel coordinates: downward red triangles, black crosses
  // (the shapes and sizes of the plotly markers they stand for); drawn again after every redraw or zoom.
  function markPaths(gd, paths) {
    const L = gd._fullLayout, xa = L.xaxis, ya = L.yaxis, W = L._size.w, H = L._size.h;
    const svg = gd.querySelector(".main-svg");
    if (!svg || !xa || !xa.l2p) return;
    const NS = "http://www.w3.org/2000/svg";
    let g = svg.querySelector("g.qg-marks");
    if (!g) { g = document.createElementNS(NS, "g"); g.setAttribute("class", "qg-marks"); svg.appendChild(g); }
    g.setAttribute("transform", `translate(${L._size.l},${L._size.t})`);
    g.textContent = "";
    for (const p of paths) {
      const h = p.size / 2, parts = [];
      for (let k = 0; k < p.x.length; k++) {
        const x = xa.l2p(xa.d2l(p.x[k])), y = ya.l2p(ya.d2l(p.y[k]));
        if (!(x >= 0 && x <= W && y >= 0 && y <= H)) continue;
        parts.push(p.kind === "flagged" ? `M${(x - h).toFixed(1)},${(y - h * 0.8).toFixed(1)}h${(2 * h).toFixed(1)}L${x.toFixed(1)},${(y + h).toFixed(1)}Z`
          : `M${(x - h).toFixed(1)},${(y - h).toFixed(1)}l${(2 * h).toFixed(1)},${(2 * h).toFixed(1)}m0,${(-2 * h).toFixed(1)}l${(-2 * h).toFixed(1)},${(2 * h).toFixed(1)}`);
      }
      const path = document.createElementNS(NS, "path");
      path.setAttribute("d", parts.join(""));
      if (p.kind === "flagged") path.setAttribute("fill", D.mark_color);
      else { path.setAttribute("fill", "none"); path.setAttribute("stroke", "black"); path.setAttribute("stroke-width", "1.2"); }
      path.setAttribute("pointer-events", "none");
      g.appendChild(path);
    }
  }

  function baseLayout(title, notes) {
    return {title: {text: title, font: {size: 14}, x: 0.02, xanchor: "left"}, plot_bgcolor: "white",
      paper_bgcolor: "white", hovermode: "closest", margin: {l: 72, r: 12, t: 44 + 16 * notes, b: 64},
      legend: {x: 1.02, y: 1, xanchor: "left", yanchor: "top", font: {size: 11}, tracegroupgap: 12},
      font: {family: "DejaVu Sans, Helvetica, Arial, sans-serif", size: 12}};
  }

  function profilePlot(div, s) {
    const M = D.map, S = M.sources[s], X = M.x, C = M.cells;
    const ks = C.id.map((_, k) => k).sort((a, b) => C.ix[a] - C.ix[b]);
    const shapes = ks.map((k) => ({type: "rect", xref: "x", yref: "paper", x0: X.edges[C.ix[k]], x1: X.edges[C.ix[k] + 1],
      y0: 0, y1: 1, fillcolor: D.colors[S.gaits[S.gait[k]]] || "#ffffff", opacity: 0.35, line: {width: 0}, layer: "below"}));
    shapes.push({type: "line", xref: "paper", x0: 0, x1: 1, y0: 0, y1: 0, line: {color: "#808080", width: 0.8}});
    const ok = ks.filter((k) => finite(C.speed[k]));
    const sd = (k) => (finite(C.speed_sd[k]) ? C.speed_sd[k] : 0);
    const px = ok.map((k) => X.positions[C.ix[k]]);
    const traces = [
      {type: "scatter", mode: "lines", x: px, y: ok.map((k) => C.speed[k] + sd(k)), line: {width: 0}, hoverinfo: "skip", showlegend: false},
      {type: "scatter", mode: "lines", x: px, y: ok.map((k) => C.speed[k] - sd(k)), line: {width: 0}, fill: "tonexty",
        fillcolor: "rgba(0,0,0,0.15)", hoverinfo: "skip", showlegend: false},
      {type: "scatter", mode: "lines", x: px, y: ok.map((k) => C.speed[k]), line: {color: "black", width: 1.3}, hoverinfo: "skip", showlegend: false},
    ];
    const markers = traces.length;
    traces.push({type: "scatter", mode: "markers", meta: {role: "cells"}, showlegend: false,
      x: ks.map((k) => X.positions[C.ix[k]]), y: ks.map((k) => (finite(C.speed[k]) ? C.speed[k] : 0)), customdata: ks.map((k) => C.id[k]),
      text: ks.map((k) => cellHover(k, s)), hovertemplate: "%{text}<extra></extra>",
      hoverlabel: {align: "left", bgcolor: "white", font: {size: 12, color: "black"}},
      marker: {size: 11, color: ks.map((k) => D.colors[S.gaits[S.gait[k]]] || "#fff"), line: {color: "black", width: 0.8},
        symbol: ks.map((k) => (finite(C.speed[k]) ? "circle" : "x")), opacity: ks.map(() => 1)}});
    if (X.column === "speed_command") {
      const e = X.edges;
      traces.push({type: "scatter", mode: "lines", x: [e[0], e[e.length - 1]], y: [e[0], e[e.length - 1]], name: "commanded",
        line: {dash: "dash", color: "#595959", width: 1}, hoverinfo: "skip"});
    }
    traces.push(...legendTraces(S.gaits));
    const layout = baseLayout(titleText(S.title, S.notes), S.notes.length);
    layout.xaxis = axisLayout(X, true);
    if (rotate(X) && X.explicit_ticks) layout.xaxis.tickangle = -45;
    let low = Math.min(...ok.map((k) => C.speed[k] - sd(k)), 0);
    layout.yaxis = {title: {text: "speed (m/s), mean ± 1 SD", font: {size: 12}}, zeroline: false, showline: true, mirror: true,
      linecolor: "#444", ticks: "outside", rangemode: "normal", autorange: true};
    if (low < 0) layout.yaxis.autorange = true; else layout.yaxis.rangemode = "tozero";
    layout.shapes = shapes;
    layout.height = 380;
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false});
    div.on("plotly_click", (ev) => {
      const p = ev.points.find((q) => q.data.meta && q.data.meta.role === "cells");
      if (p) showCell(p.customdata);
    });
    plots.push({div, kind: "markers", markers, order: ks.map((k) => C.id[k]), source: s});
  }

  function coveragePlot(div) {
    const M = D.map, K = M.gaits.length, nx = M.edges.length - 1;
    const z = grid(K, nx, null), text = grid(K, nx, null);
    for (const c of M.cells) {
      z[c.iy][c.ix] = c.quality;
      text[c.iy][c.ix] = [`<b>${esc(M.gaits[c.iy])}</b>, measured speed ${fmt(M.edges[c.ix])}-${fmt(M.edges[c.ix + 1])} m/s`,
        `${c.n} archive cell${c.n === 1 ? "" : "s"} filled (fore x hind lag)`, `best quality ${fmt(c.quality, 3)} (-score)`,
        `its elite: ${esc(c.gait)}, ${fmt(c.speed)} m/s, fore lag ${fmt(c.fore_lag)}, hind lag ${fmt(c.hind_lag)}`,
        `starts agreeing: ${esc(c.agree)}, phase spread ${fmt(c.phase_spread, 3)}`, "<i>click: the elites and their runs</i>"].join("<br>");
    }
    const ys = Array.from({length: K + 1}, (_, i) => i - 0.5);
    const counts = M.cells;
    const traces = [
      {type: "heatmap", meta: {role: "cells"}, x: M.edges, y: ys, z, text, hovertemplate: "%{text}<extra></extra>",
        colorscale: "Viridis", xgap: 1, ygap: 1, hoverongaps: false,
        hoverlabel: {align: "left", bgcolor: "white", font: {size: 12, color: "black"}},
        colorbar: {title: {text: "best quality (-score)", side: "right"}, x: 1.0, len: 0.9}},
      {type: "scatter", mode: "text", hoverinfo: "skip", showlegend: false, x: counts.map((c) => (M.edges[c.ix] + M.edges[c.ix + 1]) / 2),
        y: counts.map((c) => c.iy), text: counts.map((c) => String(c.n)), textfont: {color: "white", size: 11}},
    ];
    const overlay = traces.length;
    traces.push({type: "heatmap", x: M.edges, y: ys, z: grid(K, nx, null), hoverinfo: "skip", showscale: false,
      colorscale: [[0, "rgba(255,255,255,0.8)"], [1, "rgba(255,255,255,0.8)"]], zmin: 0, zmax: 1});
    traces.push(...legendTraces(M.gaits));
    const layout = baseLayout(esc(M.title), 0);
    layout.xaxis = {title: {text: "measured speed (m/s)"}, range: [M.edges[0], M.edges[nx]], showgrid: false, zeroline: false,
      showline: true, mirror: true, linecolor: "#444", ticks: "outside"};
    layout.yaxis = {tickvals: M.gaits.map((_, i) => i), ticktext: M.gaits, range: [-0.5, K - 0.5], showgrid: false,
      zeroline: false, showline: true, mirror: true, linecolor: "#444"};
    layout.legend.x = 1.16;
    layout.margin.l = 170;
    layout.height = Math.max(300, 60 + 34 * K + 120);
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false});
    div.on("plotly_click", (ev) => {
      const p = ev.points.find((q) => q.data.meta && q.data.meta.role === "cells");
      if (!p) return;
      const id = p.pointIndex[0] * nx + p.pointIndex[1];
      if (id in cellIndex) showCell(id);
    });
    plots.push({div, kind: "grid", overlay, nx, ny: K});
  }

  function ribbonPlot(div, s) {
    const M = D.map, S = M.sources[s], T = M.times, nT = T.length, nS = M.sets.length, K = S.gaits.length;
    const edges = T.length > 1 ? [T[0] - (T[1] - T[0]) / 2, ...T.slice(1).map((t, i) => (t + T[i]) / 2), T[nT - 1] + (T[nT - 1] - T[nT - 2]) / 2]
      : [T[0] - M.hop / 2, T[0] + M.hop / 2];
    const z = grid(nS, nT, null), text = grid(nS, nT, null);
    const R = rows();
    for (let i = 0; i < R.n; i++) {
      const c = R.cell[i], r = Math.floor(c / nT), t = c % nT;
      z[r][t] = S.gait[i];
      text[r][t] = windowHover(R, i);
    }
    const scale = K ? S.gaits.flatMap((g, i) => [[i / K, D.colors[g]], [(i + 1) / K, D.colors[g]]]) : [[0, "#fff"], [1, "#fff"]];
    const ys = Array.from({length: nS + 1}, (_, i) => i - 0.5);
    const traces = [{type: "heatmap", meta: {role: "cells"}, x: edges, y: ys, z, text, hovertemplate: "%{text}<extra></extra>",
      colorscale: scale, zmin: -0.5, zmax: Math.max(K, 1) - 0.5, showscale: false, hoverongaps: false, ygap: 3,
      hoverlabel: {align: "left", bgcolor: "white", font: {size: 12, color: "black"}}}];
    const overlay = traces.length;
    traces.push({type: "heatmap", x: edges, y: ys, z: grid(nS, nT, null), hoverinfo: "skip", showscale: false,
      colorscale: [[0, "rgba(255,255,255,0.8)"], [1, "rgba(255,255,255,0.8)"]], zmin: 0, zmax: 1});
    const tr = M.transitions.filter((t) => t.set >= 0);
    if (tr.length) {
      traces.push({type: "scatter", mode: "markers", name: "transition (up | down)", x: tr.map((t) => t.time), y: tr.map((t) => t.set),
        text: tr.map((t) => `${esc(t.direction)}: ${esc(t.from)} -> ${esc(t.to)} at ${fmt(t.time, 1)} s, command ${fmt(t.speed_command)} m/s, measured ${fmt(t.speed_mps)}`),
        hovertemplate: "%{text}<extra></extra>", marker: {symbol: tr.map((t) => (t.direction === "up" ? "triangle-up" : "triangle-down")),
          size: 10, color: "white", line: {color: "black", width: 1.2}}});
    }
    traces.push(...legendTraces(S.gaits));
    const layout = baseLayout(esc(S.title), 0);
    layout.xaxis = {title: {text: "time (s)"}, range: [edges[0], edges[edges.length - 1]], showgrid: false, zeroline: false,
      showline: true, mirror: true, linecolor: "#444", ticks: "outside"};
    layout.yaxis = {tickvals: M.sets.map((_, i) => i), ticktext: M.labels, range: [nS - 0.5, -0.5], showgrid: false,
      zeroline: false, showline: true, mirror: true, linecolor: "#444", automargin: true};
    layout.height = Math.max(260, 130 + 34 * nS);
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false});
    div.on("plotly_click", (ev) => {
      const p = ev.points.find((q) => q.data.meta && q.data.meta.role === "cells");
      if (p) showRamp(p.pointIndex[0]);
    });
    plots.push({div, kind: "grid", overlay, nx: nT, ny: nS});
  }

  function windowHover(R, i) {
    const legs = D.legs;
    const ph = legs.slice(1).map((l) => fmt(circ(R.get(`phase_${l}`, i)))).join(" ");
    const du = legs.map((l) => fmt(R.get(`duty_${l}`, i))).join(" ");
    return [`<b>set ${R.get("set_id", i)}</b>, window ${R.get("window", i)}: ${fmt(R.get("t_start", i), 1)}-${fmt(R.get("t_end", i), 1)} s, going ${esc(R.get("direction", i))}`,
      `footfall gait: <b>${esc(R.get("gait", i))}</b> (${esc(R.get("gait_quality", i) || "n/a")}); CPG gait: <b>${esc(R.get("cpg_gait", i))}</b>`,
      `command ${fmt(R.get("speed_command", i))} m/s, measured ${fmt(R.get("speed_mps", i))} m/s`,
      `phases LH RF RH: ${ph}; duty LF LH RF RH: ${du}`, "<i>click: the set's ramp</i>"].join("<br>");
  }

  function drawMaps() {
    const maps = $("qg-maps");
    const M = D.map;
    const todo = []; // every map's div first, then the plots: each is laid out at its final width
    const add = (cls, draw) => { const d = document.createElement("div"); d.className = "map " + cls; maps.appendChild(d); todo.push(() => draw(d)); };
    if (M.cells && Array.isArray(M.cells)) M.cells.forEach((c, k) => { cellIndex[c.id] = k; });
    else if (M.cells) M.cells.id.forEach((id, k) => { cellIndex[id] = k; });
    if (M.mode === "heatmap") for (const s of Object.keys(M.sources)) add("half", (d) => heatmapPlot(d, s));
    else if (M.mode === "profile") for (const s of Object.keys(M.sources)) add("half profile", (d) => profilePlot(d, s));
    else if (M.mode === "coverage") add("full", coveragePlot);
    else if (M.mode === "ribbons") {
      for (let t = 0; t < rows().n; t++) cellIndex[rows().cell[t]] = t;
      for (const s of Object.keys(M.sources)) add("full", (d) => ribbonPlot(d, s));
    }
    todo.forEach((draw) => draw());
  }

  // --- details: a clicked cell's sets ----------------------------------------------------------------------
  const MAX_CARDS = 24;
  function cellTitle(id) {
    const M = D.map;
    if (M.mode === "coverage") {
      const c = M.cells[cellIndex[id]];
      return `${esc(M.gaits[c.iy])}, measured speed ${fmt(M.edges[c.ix])}-${fmt(M.edges[c.ix + 1])} m/s: ${c.n} elite${c.n === 1 ? "" : "s"}`;
    }
    const k = cellIndex[id], C = M.cells;
    const place = M.mode === "heatmap" ? `${esc(M.x.short)} = ${esc(M.x.text[C.ix[k]])}, ${esc(M.y.short)} = ${esc(M.y.text[C.iy[k]])}`
      : `${esc(M.x.short)} = ${esc(M.x.text[C.ix[k]])}`;
    const gaits = Object.keys(M.sources).map((s) => `${SOURCE_NAME[s]} ${esc(M.sources[s].gaits[M.sources[s].gait[k]] || "n/a")}`);
    return `${place}: ${gaits.join(", ")}; ${C.n[k]} set${C.n[k] === 1 ? "" : "s"}`;
  }

  function showCell(id) {
    const box = $("qg-details");
    box.innerHTML = "";
    const h = document.createElement("h2");
    h.innerHTML = cellTitle(id);
    box.appendChild(h);
    if (D.kind === "atlas") {
      const E = rows(), Cd = cards();
      const elites = E.rowsOfCell(id);
      for (const e of elites) {
        const g = document.createElement("div");
        g.className = "group";
        const vals = D.varied.map((c) => `${esc(shortName(c))} = ${g4(E.get(c, e))}`).join(", ");
        g.innerHTML = `<h3>elite ${e}: ${esc(E.get("gait", e))}, ${fmt(E.get("speed_mps", e))} m/s, fore lag ${fmt(E.get("fore_lag", e))},
          hind lag ${fmt(E.get("hind_lag", e))}, quality ${fmt(E.get("quality", e), 3)}, ${E.get("starts_agreeing", e)} of ${E.get("starts", e)} starts agree</h3>
          <p class="params">${vals}; generation ${E.get("generation", e)}; starts (seeds) ${esc(E.get("seeds", e))}</p>`;
        box.appendChild(g);
        const mine = [];
        for (let i = 0; i < Cd.n; i++) if (Cd.get("_group", i) === e) mine.push(i);
        if (!mine.length) g.insertAdjacentHTML("beforeend", "<p class='note'>its runs are not in the atlas's runs tables</p>");
        mine.forEach((i) => g.appendChild(card(i)));
      }
    } else {
      const members = rows().rowsOfCell(id);
      members.slice(0, MAX_CARDS).forEach((i) => box.appendChild(card(i)));
      if (members.length > MAX_CARDS) {
        box.insertAdjacentHTML("beforeend", `<p class="note">${members.length - MAX_CARDS} more sets in this cell: filter by their values or download the CSV</p>`);
      }
    }
    window.qgExplore.selected = id;
    box.scrollIntoView({behavior: "instant", block: "start"});
  }

  function shortName(c) {
    const M = D.map;
    if (M.x && M.x.column === c) return M.x.short;
    if (M.y && M.y.column === c) return M.y.short;
    return (D.symbols && D.symbols[c]) || c;
  }

  function command(i) {
    const C = cards();
    return `${D.command.head} ${C.get("_cmd", i)} ${D.command.tail}`;
  }

  function card(i) {
    const C = cards(), legs = D.legs;
    const el = document.createElement("div");
    el.className = "card";
    el.id = `card-${i}`;
    const gait = C.get("gait", i), color = D.colors[gait] || "#404040";
    const head = [`<b>set ${C.get("set_id", i)}</b>`, `seed ${C.get("seed", i)}`];
    if (C.has("replicate")) head.push(`replicate ${C.get("replicate", i)}`);
    const fell = C.get("fell", i) ? "yes" : (C.get("diverged", i) ? "diverged" : "no");
    const ph = legs.slice(1).map((l) => fmt(circ(C.get(`phase_${l}`, i)))).join(" ");
    const cph = legs.slice(1).map((l) => fmt(circ(C.get(`cpg_phase_${l}`, i)))).join(" ");
    const du = legs.map((l) => fmt(C.get(`duty_${l}`, i))).join(" ");
    const varied = D.varied.map((c) => `<tr><th>${esc(shortName(c))}</th><td>${g4(C.get(c, i))}</td></tr>`).join("");
    el.innerHTML = `
      <div class="card-head"><span class="swatch" style="background:${color}"></span>${head.join(" · ")}</div>
      <div class="card-body">
        <table class="kv">
          <tr><th>footfall gait</th><td><b>${esc(gait)}</b> (${esc(C.get("gait_quality", i) || "n/a")})</td></tr>
          <tr><th>CPG gait</th><td><b>${esc(C.get("cpg_gait", i))}</b></td></tr>
          <tr><th>speed</th><td>${fmt(C.get("speed_mps", i))} m/s, Froude ${fmt(C.get("froude", i))}, stride ${fmt(C.get("stride_period", i), 3)} s</td></tr>
          <tr><th>phases LH RF RH</th><td>${ph} (CPG ${cph})</td></tr>
          <tr><th>duty LF LH RF RH</th><td>${du}</td></tr>
          <tr><th>fell</th><td>${fell}</td></tr>
          ${varied}
        </table>
        <div class="media"><div class="diagram" id="diagram-${i}"></div><div class="gif" id="gif-${i}"></div></div>
      </div>
      <div class="cmd"><pre id="cmd-${i}">${esc(command(i))}</pre><button class="copy" data-for="cmd-${i}">copy</button></div>`;
    el.querySelector(".copy").addEventListener("click", (ev) => {
      const text = $(ev.target.dataset.for).textContent;
      if (navigator.clipboard) navigator.clipboard.writeText(text).catch(() => {});
      ev.target.textContent = "copied";
    });
    setTimeout(() => { fillDiagram(i); fillGif(i); }, 0);
    return el;
  }

  function fillDiagram(i) {
    const div = $(`diagram-${i}`);
    if (!div) return;
    const d = diagramsOf()[String(i)];
    if (d) return drawDiagram(div, d, i);
    if (SERVE) {
      div.innerHTML = "<p class='note'>simulating this set for its gait diagram…</p>";
      fetch(`api/diagram?pos=${i}`).then((r) => (r.ok ? r.json() : r.text().then((t) => { throw new Error(t); })))
        .then((dd) => { diagramsOf()[String(i)] = dd; div.innerHTML = ""; drawDiagram(div, dd, i); })
        .catch((e) => { div.innerHTML = `<p class='note'>no diagram: ${esc(e.message)}</p>`; });
      return;
    }
    div.innerHTML = `<p class="note">No gait diagram in this page for this set (it carries those of
      ${Object.keys(diagramsOf()).length} sets): open the run with <code>quadgait explore --serve</code>, or run
      the command below with <code>--plot gait.png</code>.</p>`;
  }

  function fillGif(i) {
    const div = $(`gif-${i}`);
    if (!div) return;
    const g = gifsOf()[String(i)];
    if (g) { div.innerHTML = `<img alt="the set walking" src="data:image/gif;base64,${g}">`; return; }
    if (SERVE) {
      const b = document.createElement("button");
      b.textContent = "render a GIF";
      b.addEventListener("click", () => {
        div.innerHTML = "<p class='note'>rendering…</p>";
        fetch(`api/gif?pos=${i}`).then((r) => (r.ok ? r.blob() : r.text().then((t) => { throw new Error(t); })))
          .then((bl) => { div.innerHTML = ""; const img = document.createElement("img"); img.alt = "the set walking"; img.src = URL.createObjectURL(bl); div.appendChild(img); })
          .catch((e) => { div.innerHTML = `<p class='note'>no GIF: ${esc(e.message)}</p>`; });
      });
      div.appendChild(b);
    }
  }

  function drawDiagram(div, d, i) {
    const color = D.colors[d.gait] || "#404040", dt = d.dt, t0 = d.t0;
    const bars = (pairs, y, w) => {
      const out = {base: [], x: [], y: [], width: []};
      pairs.forEach((p, leg) => {
        for (let k = 0; k + 1 < p.length; k += 2) { out.base.push(t0 + p[k] * dt); out.x.push(p[k + 1] * dt); out.y.push(leg + y); out.width.push(w); }
      });
      return out;
    };
    const foot = bars(d.foot, -0.17, 0.5), cpg = bars(d.cpg, 0.24, 0.2), scuff = bars(d.scuffs, -0.17, 0.5);
    const st = {x: [], y: []};
    d.stutters.forEach((p, leg) => { for (let k = 0; k + 1 < p.length; k += 2) { st.x.push(t0 + (p[k] + p[k + 1] / 2) * dt); st.y.push(leg - 0.46); } });
    const traces = [
      Object.assign({type: "bar", orientation: "h", name: "foot contact", marker: {color}, hoverinfo: "skip"}, foot),
      Object.assign({type: "bar", orientation: "h", name: "CPG stance", marker: {color: D.cpg_color}, hoverinfo: "skip"}, cpg),
      Object.assign({type: "bar", orientation: "h", name: "scuff (contact in a CPG swing)", hoverinfo: "skip",
        marker: {color: "rgba(0,0,0,0)", line: {color: D.mark_color, width: 1.2}}}, scuff),
      {type: "scatter", mode: "markers", name: "stutter (lift in a CPG stance)", x: st.x, y: st.y, hoverinfo: "skip",
        marker: {symbol: "triangle-down", color: D.mark_color, size: 7}},
    ];
    const duty = D.legs.map((l, j) => `${l} ${fmt(d.duty[j])}`).join(" ");
    const title = `footfalls: ${esc(d.gait)} (${esc(d.gait_quality || "n/a")})   CPG: ${esc(d.cpg_gait)}   speed ${fmt(d.speed)} m/s<br>duty ${duty}`;
    const layout = {title: {text: title, font: {size: 12}}, barmode: "overlay", height: 300, margin: {l: 40, r: 24, t: 52, b: 72},
      xaxis: {title: {text: "time (s)", font: {size: 11}}, range: [t0, t0 + d.n * dt], zeroline: false, showline: true, mirror: true, linecolor: "#444"},
      yaxis: {range: [3.6, -0.6], tickvals: [0, 1, 2, 3], ticktext: D.legs, zeroline: false, showgrid: false, showline: true, mirror: true, linecolor: "#444"},
      legend: {orientation: "h", x: 0.5, xanchor: "center", y: -0.32, font: {size: 10}}, plot_bgcolor: "white",
      font: {family: "DejaVu Sans, Helvetica, Arial, sans-serif"}};
    Plotly.newPlot(div, traces, layout, {displaylogo: false, responsive: true, displayModeBar: false});
    if (d.recorded_gait && d.recorded_gait !== d.gait) {
      div.insertAdjacentHTML("afterend", `<p class="note warn">re-simulated gait ${esc(d.gait)} differs from the recorded ${esc(d.recorded_gait)}</p>`);
    }
    div.dataset.gait = d.gait;
  }

  // --- a ramp's set ----------------------------------------------------------------------------------------
  function showRamp(r) {
    const M = D.map, R = rows(), box = $("qg-details"), nT = M.times.length;
    const sid = M.sets[r];
    const mine = [];
    for (let i = 0; i < R.n; i++) if (Math.floor(R.cell[i] / nT) === r) mine.push(i);
    const first = mine[0];
    const fixed = Object.entries(M.fixed).map(([k, v]) => `${esc(k)} = ${g4(v)}`).join(", ") || "none";
    box.innerHTML = `<h2>${esc(M.labels[r])}: seed ${R.get("seed", first)}, ramp ${esc(R.get("leg_reached", first))}</h2>
      <p class="params">fixed values: ${fixed}</p><div class="ramp" id="ramp-plot"></div>
      <div class="cmd"><pre id="cmd-ramp">${esc(D.ramp_command)}</pre><button class="copy" data-for="cmd-ramp">copy</button></div>
      <p class="note">That command runs the whole ramp run again (every set; this is set ${sid}), into a new directory. quadgait run does not ramp.</p>`;
    box.querySelector(".copy").addEventListener("click", (ev) => {
      if (navigator.clipboard) navigator.clipboard.writeText($("cmd-ramp").textContent).catch(() => {});
      ev.target.textContent = "copied";
    });
    const t = mine.map((i) => R.get("time", i));
    const cmd = mine.map((i) => R.get("speed_command", i)), meas = mine.map((i) => R.get("speed_mps", i));
    const top = 1.2 * Math.max(...cmd, ...meas.filter(finite), 0.1), band = 0.14 * top;
    const hop = M.hop;
    const traces = [];
    const byGait = {};
    mine.forEach((i, k) => { const g = R.get("gait", i); (byGait[g] = byGait[g] || []).push(t[k]); });
    for (const [g, ts] of Object.entries(byGait)) {
      traces.push({type: "bar", x: ts, y: ts.map(() => band), base: ts.map(() => -band), width: ts.map(() => hop), name: g,
        marker: {color: D.colors[g] || "#000"}, hoverinfo: "skip"});
    }
    traces.push({type: "scatter", mode: "lines", x: t, y: cmd, name: "command", line: {color: "black", width: 1.4}});
    traces.push({type: "scatter", mode: "lines", x: t, y: meas, name: "measured", line: {color: "#1f77b4", width: 1.2}});
    const shapes = [], ann = [];
    M.transitions.filter((q) => q.set === r).forEach((q, k) => {
      shapes.push({type: "line", x0: q.time, x1: q.time, yref: "paper", y0: 0, y1: 1, line: {color: "#555", width: 1, dash: q.direction === "up" ? "dash" : "dot"}});
      ann.push({x: q.time, y: top * (0.98 - 0.2 * (k % 3)), text: `${esc(q.from)}->${esc(q.to)}<br>${fmt(q.speed_command)} m/s`, showarrow: false,
        xanchor: "left", yanchor: "top", font: {size: 10}});
    });
    Plotly.newPlot($("ramp-plot"), traces, {height: 320, barmode: "overlay", shapes, annotations: ann, plot_bgcolor: "white",
      xaxis: {title: {text: "time (s)"}, showline: true, mirror: true, linecolor: "#444"}, yaxis: {title: {text: "m/s"}, range: [-band * 1.05, top],
        showline: true, mirror: true, linecolor: "#444"}, margin: {l: 50, r: 10, t: 20, b: 50}, legend: {orientation: "h", y: -0.25}},
    {displaylogo: false, responsive: true});
    window.qgExplore.selected = r;
  }

  // --- filters and the CSV -------------------------------------------------------------------------------
  let MATCH = null; // Uint8Array over the rows, or null: everything matches
  function buildFilters() {
    const box = $("qg-filters");
    const F = D.filters;
    const what = {sweep: "sets", atlas: "elites", ramp: "windows"}[D.kind];
    let html = "<h2>Filter</h2>";
    for (const r of F.ranges) {
      html += `<div class="range"><label title="${esc(r.label)}">${esc(shortName(r.column))}</label>
        <input type="number" step="any" data-col="${esc(r.column)}" data-end="min" value="${r.min}">
        <span>to</span><input type="number" step="any" data-col="${esc(r.column)}" data-end="max" value="${r.max}"></div>`;
    }
    for (const c of F.choices) {
      html += `<fieldset data-col="${esc(c.column)}"><legend>${esc(c.column)}</legend>` + c.values.map((v) =>
        `<label class="choice"><input type="checkbox" checked value="${esc(v)}"><span class="swatch" style="background:${D.colors[v] || "#ddd"}"></span>${esc(v)}</label>`).join("") + "</fieldset>";
    }
    html += `<p id="qg-count">all ${D.n_rows} ${what}</p><button id="qg-csv">download the filtered ${what} (CSV)</button>
      <button id="qg-reset">reset</button>`;
    box.innerHTML = html;
    box.querySelectorAll("input").forEach((el) => el.addEventListener("change", applyFilter));
    $("qg-csv").addEventListener("click", downloadCsv);
    $("qg-reset").addEventListener("click", () => { buildFilters(); applyFilter(); });
  }

  function readFilter() {
    const box = $("qg-filters");
    const ranges = [];
    for (const r of D.filters.ranges) {
      const lo = parseFloat(box.querySelector(`input[data-col="${r.column}"][data-end="min"]`).value);
      const hi = parseFloat(box.querySelector(`input[data-col="${r.column}"][data-end="max"]`).value);
      const eps = 1e-9 * Math.max(1, Math.abs(r.min), Math.abs(r.max));
      if ((isFinite(lo) && lo > r.min + eps) || (isFinite(hi) && hi < r.max - eps)) {
        ranges.push({column: r.column, lo: isFinite(lo) ? lo - eps : -Infinity, hi: isFinite(hi) ? hi + eps : Infinity});
      }
    }
    const choices = [];
    box.querySelectorAll("fieldset").forEach((fs) => {
      const all = fs.querySelectorAll("input"), on = new Set();
      all.forEach((el) => { if (el.checked) on.add(el.value); });
      if (on.size < all.length) choices.push({column: fs.dataset.col, on});
    });
    return {ranges, choices};
  }

  function applyFilter() {
    const {ranges, choices} = readFilter();
    const R = rows();
    const what = {sweep: "sets", atlas: "elites", ramp: "windows"}[D.kind];
    if (!ranges.length && !choices.length) {
      MATCH = null;
    } else {
      MATCH = new Uint8Array(R.n);
      for (let i = 0; i < R.n; i++) {
        let ok = true;
        for (const f of ranges) { const v = R.get(f.column, i); if (!(finite(v) && v >= f.lo && v <= f.hi)) { ok = false; break; } }
        if (ok) for (const f of choices) { if (!f.on.has(String(R.get(f.column, i)))) { ok = false; break; } }
        MATCH[i] = ok ? 1 : 0;
      }
    }
    const hit = new Set();
    let n = 0;
    for (let i = 0; i < R.n; i++) if (!MATCH || MATCH[i]) { n++; hit.add(R.cell[i]); }
    $("qg-count").textContent = MATCH ? `${n} of ${R.n} ${what} match, in ${hit.size} map cell${hit.size === 1 ? "" : "s"}` : `all ${R.n} ${what}`;
    for (const p of plots) {
      if (p.kind === "grid") {
        const z = grid(p.ny, p.nx, null);
        if (MATCH) for (const id of Object.keys(cellIndex)) { const c = Number(id); if (!hit.has(c)) z[Math.floor(c / p.nx)][c % p.nx] = 1; }
        Plotly.restyle(p.div, {z: [z]}, [p.overlay]);
      } else {
        Plotly.restyle(p.div, {"marker.opacity": [p.order.map((id) => (!MATCH || hit.has(id) ? 1 : 0.15))]}, [p.markers]);
      }
    }
    window.qgExplore.matched = n;
    return n;
  }

  function csvText() {
    const R = rows();
    const names = R.names.filter((c) => !c.startsWith("_"));
    const withCmd = D.kind === "sweep";
    const q = (v) => { const s = v === null || v === undefined ? "" : String(v); return /[",\n]/.test(s) ? `"${s.replace(/"/g, '""')}"` : s; };
    const lines = [names.concat(withCmd ? ["command"] : []).map(q).join(",")];
    for (let i = 0; i < R.n; i++) {
      if (MATCH && !MATCH[i]) continue;
      const row = names.map((c) => q(R.get(c, i)));
      if (withCmd) row.push(q(command(i)));
      lines.push(row.join(","));
    }
    return lines.join("\n") + "\n";
  }

  function downloadCsv() {
    const url = URL.createObjectURL(new Blob([csvText()], {type: "text/csv"}));
    const a = document.createElement("a");
    a.href = url;
    a.download = `${D.name}-filtered.csv`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  }

  // --- start ---------------------------------------------------------------------------------------------
  // Where a map cell's centre is on the screen (viewport pixels): what a test clicks.
  function cellPoint(mapIndex, id) {
    const p = plots[mapIndex], gd = p.div, L = gd._fullLayout, M = D.map, rect = gd.getBoundingClientRect();
    let x, y;
    if (M.mode === "coverage") {
      const c = M.cells[cellIndex[id]];
      x = (M.edges[c.ix] + M.edges[c.ix + 1]) / 2; y = c.iy;
    } else if (M.mode === "ribbons") {
      x = M.times[id % M.times.length]; y = Math.floor(id / M.times.length);
    } else {
      const k = cellIndex[id];
      x = M.x.positions[M.cells.ix[k]];
      y = M.mode === "heatmap" ? M.y.positions[M.cells.iy[k]] : (finite(M.cells.speed[k]) ? M.cells.speed[k] : 0);
    }
    const xa = L.xaxis, ya = L.yaxis;
    return {x: rect.left + L._size.l + xa.l2p(xa.d2l(x)), y: rect.top + L._size.t + ya.l2p(ya.d2l(y))};
  }

  window.qgExplore = {ready: false, showCell, showRamp, csv: csvText, applyFilter, cellPoint, data: D, selected: null,
    matched: null, cellOfRow: (i) => rows().cell[i], overlay: (m) => plots[m].div.data[plots[m].overlay].z};
  header();
  buildFilters();
  drawMaps();
  window.qgExplore.ready = true;
  window.qgExplore.readyAt = performance.now();
  document.body.dataset.ready = "1";
  Object.assign(API, {});
})();
