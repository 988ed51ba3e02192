// The sweep explorer's page logic (reports/explorer.py writes the data and the Vega-Lite specs):
// it fills the specs with the cells of the chosen axes and slice, draws them with vegaEmbed, and
// on a click shows that cell's instances and, per initial condition, its trajectory and cluster
// plot decoded from the embedded 8-bit traces. No network: everything is in this file.
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("explorer-data").textContent);
  const C = D.cells.data, I = D.instances.data, nCells = C.cell.length;
  const cellIndex = new Map(C.cell.map((c, j) => [c, j]));
  const axisByKey = new Map(D.axes.map((a) => [a.key, a]));
  const state = { x: D.axes[0].key, y: D.axes[1].key, slice: {}, menu: D.menuDefault, cell: null };
  for (const a of D.axes) state.slice[a.key] = a.values[0];
  let views = [], runViews = [], traceLines = null;

  const $ = (id) => document.getElementById(id);
  const el = (tag, attrs, text) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    return e;
  };
  const label = (k) => (axisByKey.has(k) ? axisByKey.get(k).label : k);
  const clone = (o) => JSON.parse(JSON.stringify(o));

  function fmt(v) {
    if (v === null || v === undefined || (typeof v === "number" && !isFinite(v))) return "–";
    if (typeof v === "boolean") return v ? "yes" : "no";
    if (typeof v !== "number") return String(v);
    if (Number.isInteger(v)) return String(v);
    const a = Math.abs(v);
    const s = a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(3) : v.toPrecision(4);
    return s.includes("e") ? s : s.replace(/\.?0+$/, "");
  }

  // The rectangle of each value on an axis: from half-way to its neighbours.
  function edges(values) {
    const m = new Map(), n = values.length;
    if (n === 1) {
      const h = Math.abs(values[0]) * 0.05 || 0.025;
      m.set(values[0], [values[0] - h, values[0] + h]);
      return m;
    }
    values.forEach((v, i) => {
      const lo = i > 0 ? (values[i - 1] + v) / 2 : v - (values[1] - v) / 2;
      const hi = i < n - 1 ? (v + values[i + 1]) / 2 : v + (v - values[n - 2]) / 2;
      m.set(v, [lo, hi]);
    });
    return m;
  }

  const others = () => D.axes.filter((a) => a.key !== state.x && a.key !== state.y);
  const inSlice = (j) => others().every((a) => C[a.key][j] === state.slice[a.key]);

  function cellLabel(j) {
    const parts = D.axes.map((a) => `${a.label} = ${fmt(C[a.key][j])}`);
    return `cell ${C.cell[j]}: ${parts.join(", ")}`;
  }

  function mapRows(column) {
    const ex = edges(axisByKey.get(state.x).values), ey = edges(axisByKey.get(state.y).values);
    const rows = [];
    for (let j = 0; j < nCells; j++) {
      if (!inSlice(j)) continue;
      const row = {};
      for (const c of D.cells.columns) row[c] = C[c][j];
      const xv = C[state.x][j], yv = C[state.y][j];
      [row._x0, row._x1] = ex.get(xv);
      [row._y0, row._y1] = ey.get(yv);
      row._xc = xv; row._yc = yv;
      row._v = C[column][j];
      row._still = C.p_still ? C.p_still[j] >= 0.5 : false;
      row._label = cellLabel(j);
      rows.push(row);
    }
    return rows;
  }

  function setTitles(spec, xt, yt) {
    for (const s of spec.layer || [spec]) {
      if (s.encoding.x) s.encoding.x.title = xt;
      if (s.encoding.y) s.encoding.y.title = yt;
    }
  }

  const embedOptions = { mode: "vega-lite", renderer: "svg",
                         actions: { export: true, source: false, compiled: false, editor: false } };

  function controls() {
    const box = $("controls");
    box.textContent = "";
    const select = (name, options, value, onChange, text) => {
      const lab = el("label", {}, name + " ");
      const s = el("select", { id: "select-" + name.replace(/\W+/g, "-") });
      for (const o of options) {
        const opt = el("option", { value: String(o) }, text ? text(o) : String(o));
        if (o === value) opt.selected = true;
        s.append(opt);
      }
      s.addEventListener("change", () => onChange(s.value));
      lab.append(s);
      box.append(lab);
    };
    const keys = D.axes.map((a) => a.key);
    if (keys.length > 2) {
      select("x axis", keys, state.x, (v) => { if (v === state.y) state.y = state.x; state.x = v; redraw(); }, label);
      select("y axis", keys, state.y, (v) => { if (v === state.x) state.x = state.y; state.y = v; redraw(); }, label);
    }
    for (const a of others()) {
      if (a.values.length < 2) continue;
      select(a.label, a.values, state.slice[a.key], (v) => { state.slice[a.key] = Number(v); redraw(); }, fmt);
    }
    select("fourth map", D.menu, state.menu, (v) => { state.menu = v; redraw(); });
  }

  async function drawMaps() {
    for (const v of views) v.finalize();
    views = [];
    const box = $("maps");
    box.textContent = "";
    const maps = D.maps.concat([{ column: state.menu, title: state.menu }]);
    const xt = label(state.x), yt = label(state.y);
    await Promise.all(maps.map(async (m, k) => {
      const wrap = el("div", { class: "map", id: "map-" + k, "data-column": m.column });
      wrap.append(el("h3", {}, m.title));
      const chart = el("div", {});
      wrap.append(chart);
      box.append(wrap);
      const rows = mapRows(m.column);
      let spec = clone(m.column === "majority_class" ? D.specs.classMap : D.specs.map);
      if (spec.layer && !rows.some((r) => r._still)) {     // no cell at rest: the class layer alone
        spec = Object.assign(spec.layer[0], { width: spec.width, height: spec.height, params: spec.params,
                                              config: spec.config });
      }
      setTitles(spec, xt, yt);
      if (m.column !== "majority_class" && /^(p_|frac_)/.test(m.column)) spec.encoding.color.scale.domain = [0, 1];
      spec.datasets = { cells: rows };
      const res = await vegaEmbed(chart, spec, embedOptions);
      res.view.addEventListener("click", (event, item) => {
        if (item && item.datum && item.datum.cell !== undefined) showCell(item.datum.cell);
      });
      views.push(res.view);
    }));
    if (state.cell !== null) await highlight(state.cell);
    box.dataset.ready = "1";
  }

  async function highlight(cell) {
    await Promise.all(views.map((v) => v.signal("sel", cell).runAsync()));
  }

  async function redraw() {
    controls();
    await drawMaps();
  }

  // The traces of cell row j: its line of the traces text, base64 of the zlib-compressed
  // fixed-size records of its instances; record k: 6 float32 scales, x and y per step, u_out.
  async function cellTraces(j) {
    const T = D.traces;
    if (!T) return null;
    if (traceLines === null) traceLines = $("explorer-traces").textContent.trim().split("\n");
    const bin = atob(traceLines[j]);
    const packed = new Uint8Array(bin.length);
    for (let k = 0; k < bin.length; k++) packed[k] = bin.charCodeAt(k);
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("deflate"));
    const bytes = new Uint8Array(await new Response(stream).arrayBuffer());
    const n = T.steps, w = T.window * T.nElements, out = [];
    for (let k = 0; k < C._n[j]; k++) {
      const i = C._first[j] + k, o = k * T.recordBytes;
      if (!T.present[i]) { out.push(null); continue; }
      const dv = new DataView(bytes.buffer, o, 24);
      const s = [0, 1, 2, 3, 4, 5].map((m) => dv.getFloat32(4 * m, true));
      const back = (offset, len, lo, hi) => {
        const v = new Float64Array(len);
        for (let m = 0; m < len; m++) {
          const q = bytes[o + offset + m];
          v[m] = q === 255 ? NaN : lo + (q / 254) * (hi - lo);
        }
        return v;
      };
      out.push({ x: back(24, n, s[0], s[1]), y: back(24 + n, n, s[2], s[3]), u: back(24 + 2 * n, w, s[4], s[5]) });
    }
    return out;
  }

  function fill(template, values) {
    return template.replace(/\{(\w+)\}/g, (m, k) => (k in values ? String(values[k]) : m));
  }

  function commandValues(j, i) {
    const v = { cell: C.cell[j], ic: I.ic[i], seed: I.seed[i] };
    for (const k of D.params) v[k.replace(/\./g, "__")] = C[k][j];     // explorer.py's placeholder()
    return v;
  }

  function table(first, n) {
    const cols = D.instances.columns;
    const thead = $("instances").querySelector("thead"), tbody = $("instances").querySelector("tbody");
    thead.textContent = ""; tbody.textContent = "";
    const tr = el("tr");
    for (const c of cols) tr.append(el("th", {}, c));
    thead.append(tr);
    for (let i = first; i < first + n; i++) {
      const row = el("tr", { "data-ic": String(I.ic[i]) });
      for (const c of cols) {
        const td = el("td", {}, fmt(I[c][i]));
        if (c === "order_class") td.className = "cls-" + I[c][i];
        row.append(td);
      }
      row.addEventListener("click", () => {
        const card = $("ic-" + I.ic[i]);
        if (card) { card.scrollIntoView({ behavior: "smooth", block: "center" }); card.classList.add("flash");
                    setTimeout(() => card.classList.remove("flash"), 1200); }
      });
      tbody.append(row);
    }
  }

  async function showCell(cell) {
    const j = cellIndex.get(cell);
    if (j === undefined) return;
    state.cell = cell;
    const section = $("cell");
    delete section.dataset.ready;
    section.hidden = false;
    const first = C._first[j], n = C._n[j];
    $("cell-title").textContent = `${cellLabel(j)} — ${n} initial condition${n === 1 ? "" : "s"}`;
    const skip = new Set(["cell", "_first", "_n"].concat(D.params));
    $("cell-values").textContent = D.cells.columns.filter((c) => !skip.has(c))
      .map((c) => `${c} ${fmt(C[c][j])}`).join(" · ");
    table(first, n);
    if (history.replaceState) history.replaceState(null, "", "#cell=" + cell);
    await highlight(cell);

    for (const v of runViews) v.finalize();
    runViews = [];
    const runs = $("runs");
    runs.textContent = "";
    const note = $("traces-note");
    note.hidden = !!D.traces;
    note.textContent = D.traces ? ""
      : "This sweep kept no traces (grid --no-traces): the commands below re-run an instance.";
    let decoded = new Array(n).fill(null);
    if (D.traces) {
      try {
        decoded = await cellTraces(j);
      } catch (err) {
        note.hidden = false;
        note.textContent = "The traces could not be decoded in this browser (it needs DecompressionStream): " + err;
      }
    }
    if (state.cell !== cell) return;            // another cell was clicked meanwhile
    let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
    for (const t of decoded) {
      if (!t) continue;
      [t.x, t.y].forEach((a, d) => {
        for (const v of a) if (isFinite(v)) { lo[d] = Math.min(lo[d], v); hi[d] = Math.max(hi[d], v); }
      });
    }
    // one square box for every IC of the cell: equal scales on x and y, comparable amplitudes
    const half = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1e-6) * 0.55;
    const mid = isFinite(lo[0]) && isFinite(lo[1]) ? [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2] : [0, 0];
    const jobs = [];
    for (let k = 0; k < n; k++) {
      const i = first + k, t = decoded[k];
      const card = el("div", { class: "ic-card", id: "ic-" + I.ic[i], "data-ic": String(I.ic[i]) });
      const head = [`IC ${I.ic[i]}`, `seed ${I.seed[i]}`];
      if (I.order_class) head.push(`class ${I.order_class[i]}`);
      if (I.lyap_max) head.push(`λmax ${fmt(I.lyap_max[i])}`);
      if (I.lyap_true) head.push(`true exponent ${fmt(I.lyap_true[i])}`);
      if (I.n_clusters) head.push(`${fmt(I.n_clusters[i])} clusters`);
      card.append(el("h3", {}, head.join(" · ")));
      const chart = el("div", { class: "ic-chart" });
      card.append(chart);
      const values = commandValues(j, i);
      card.append(el("pre", { class: "cmd run" }, fill(D.commands.run, values)));
      card.append(el("pre", { class: "cmd render" }, fill(D.commands.render, values)));
      runs.append(card);
      if (!t) { chart.textContent = D.traces ? "no trace for this instance" : ""; continue; }
      const traj = [];
      for (let s = 0; s + 1 < t.x.length; s++) {
        if (isFinite(t.x[s]) && isFinite(t.y[s]) && isFinite(t.x[s + 1]) && isFinite(t.y[s + 1]))
          traj.push({ x: t.x[s], y: t.y[s], x2: t.x[s + 1], y2: t.y[s + 1], step: s + 1 });
      }
      const clusters = [], N = D.traces.nElements;
      for (let s = 0; s < D.traces.window; s++)
        for (let e = 0; e < N; e++) {
          const u = t.u[s * N + e];
          if (isFinite(u)) clusters.push({ i: e, u: u, step: D.traces.uOutFirstStep + s });
        }
      const spec = clone(D.specs.ic);
      for (const ch of ["x", "y"]) {
        const d = ch === "x" ? 0 : 1;
        spec.hconcat[0].encoding[ch].scale.domain = [mid[d] - half, mid[d] + half];
      }
      spec.hconcat[1].title = `cluster plot, steps ${D.traces.uOutFirstStep}–${D.traces.steps - 1}`;
      spec.datasets = { traj: traj, clusters: clusters };
      jobs.push(vegaEmbed(chart, spec, embedOptions).then((res) => runViews.push(res.view)));
    }
    await Promise.all(jobs);
    if (state.cell === cell) section.dataset.ready = String(cell);
  }

  function header() {
    const s = D.setup;
    const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
    $("title").textContent = `${s.name || "sweep"}: ${plural(nCells, "cell")}, ${plural(I.ic.length, "instance")}`;
    const bits = [s.model, s.rule ? `Type-${s.rule}` : null, s.sensor ? `${s.sensor} sensor` : null,
                  s.steps ? `${s.steps} steps` : null, s.ics ? `${s.ics} ICs per cell` : null,
                  s.backend ? `backend ${s.backend}` : null];
    $("setup").textContent = bits.filter((b) => b).join(" · ");
  }

  window.cmsweepExplorer = { data: D, cellTraces: cellTraces, showCell: showCell, state: state };
  header();
  redraw().then(() => {
    const m = /^#cell=(\d+)$/.exec(location.hash);
    if (m) showCell(Number(m[1]));
  });
})();
