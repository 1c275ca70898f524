// The run player: decodes the runs injected by `render_html`, draws one canvas per run and
// one chart per metric, and keeps every run on one clock. Plain JavaScript, no framework,
// no network. The data format is documented in src/wire.rs.
//
// Why one long file: the page is one self-contained HTML file with no network, so the
// script is inlined as one asset without a bundler or module loader. It reads top to
// bottom in sections (constants, data, the clock, page elements, canvas drawing, charts,
// layout and rendering, input, start, the self-test), each behind a `// ----- name -----`
// rule.
'use strict';
(() => {
  // ----- constants ---------------------------------------------------------------------

  /** Robot colours, chosen by `id % 10` (so a robot keeps its colour across runs). */
  const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd',
    '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];
  /** Run colours in the charts and the panel headings. */
  const RUN_COLOURS = ['#1d4ed8', '#dc2626', '#059669', '#7c3aed', '#d97706', '#0891b2'];
  const COLOUR = {
    page: '#ffffff',
    region: '#f6f7f9',
    regionEdge: '#374151',
    cellEdge: '#8b97a3',
    targetLine: 'rgba(17, 24, 39, 0.35)',
    target: '#111827',
    robotEdge: '#1f2937',
    sensor: '#4b5563',
    light: '#facc15',
    lightEdge: '#a16207',
    estimate: '#c026d3',
    cursor: '#e11d48',
    hover: '#111827',
    grid: '#e5e7eb',
    axis: '#6b7280',
  };
  /** Each robot colour at 75 % over the region's colour: the trails. */
  const TRAIL_COLOURS = PALETTE.map((hex) => mixHex(hex, COLOUR.region, 0.75));
  /**
   * Shapes per path before it is painted and a new one begun: the software rasteriser
   * paints 40 paths of 25 cells several times faster than one path of 1,000.
   */
  const PATH_CHUNK = 25;
  /** Trail segments per path, likewise. */
  const TRAIL_CHUNK = 400;
  /** Canvas margin around the region, CSS px. */
  const MARGIN_PX = 12;
  const CHART_H_PX = 118;
  const CHART_PAD = { left: 50, right: 8, top: 6, bottom: 18 };
  /** Above this many robots in a frame, cells start as edges only (no tint). */
  const DENSE_ROBOTS = 300;
  /** Self-test: each frame is drawn this many times and the fastest counts. */
  const DRAW_REPEATS = 3;
  /** Play ticks come with animation frames, or after this long without one. */
  const TICK_FALLBACK_MS = 50;
  /** A paused tab or a slow frame advances play by at most this much wall time. */
  const MAX_TICK_S = 0.25;

  /** `a` weighted `w` plus `b` weighted `1 - w`, as a CSS colour. */
  function mixHex(a, b, w) {
    const pa = parseInt(a.slice(1), 16);
    const pb = parseInt(b.slice(1), 16);
    const channel = (shift) => Math.round(w * ((pa >> shift) & 255) + (1 - w) * ((pb >> shift) & 255));
    return `rgb(${channel(16)}, ${channel(8)}, ${channel(0)})`;
  }

  // ----- data --------------------------------------------------------------------------

  const startMs = performance.now();
  const hash = parseHash(location.hash);
  const dataElement = document.getElementById('player-data');
  const page = JSON.parse(dataElement.textContent);
  // Decoded below; dropping the text keeps the DOM (and a --dump-dom) small.
  dataElement.remove();
  const runs = page.runs.map(decodeRun);
  const decodedMs = performance.now();

  function parseHash(text) {
    const out = { selftest: false, t: null };
    for (const part of text.replace(/^#/, '').split('&')) {
      const [key, value] = part.split('=');
      if (key === 'selftest') out.selftest = true;
      if (key === 't' && Number.isFinite(Number(value))) out.t = Number(value);
    }
    return out;
  }

  /** One run from its wire form into typed arrays in metres, with a track per robot id. */
  function decodeRun(raw, runIndex) {
    const x0 = raw.region[0];
    const y0 = raw.region[1];
    const q = raw.q;
    const n = raw.t.length;
    const tracks = new Map();
    const frames = new Array(n);
    for (let k = 0; k < n; k++) {
      const f = raw.frames[k];
      const m = f.id.length;
      const ids = Uint32Array.from(f.id);
      const pos = new Float64Array(2 * m);
      const tgt = new Float64Array(2 * m);
      const bucket = new Uint8Array(m);
      const cellStart = new Uint32Array(m + 1);
      let vertices = 0;
      for (let j = 0, c = 0; j < m; j++) {
        vertices += f.c[c];
        c += 1 + 2 * f.c[c];
      }
      const cell = new Float64Array(2 * vertices);
      const track = new Array(m);
      const trackIndex = new Uint32Array(m);
      let c = 0;
      let v = 0;
      for (let j = 0; j < m; j++) {
        const ix = f.p[2 * j];
        const iy = f.p[2 * j + 1];
        pos[2 * j] = x0 + ix * q;
        pos[2 * j + 1] = y0 + iy * q;
        tgt[2 * j] = x0 + (ix + f.g[2 * j]) * q;
        tgt[2 * j + 1] = y0 + (iy + f.g[2 * j + 1]) * q;
        const count = f.c[c++];
        cellStart[j] = v;
        for (let i = 0; i < count; i++, v++) {
          cell[2 * v] = x0 + (ix + f.c[c++]) * q;
          cell[2 * v + 1] = y0 + (iy + f.c[c++]) * q;
        }
        bucket[j] = ids[j] % PALETTE.length;
        let tr = tracks.get(ids[j]);
        if (!tr) {
          tr = { id: ids[j], k: [], x: [], y: [] };
          tracks.set(ids[j], tr);
        }
        trackIndex[j] = tr.k.length;
        tr.k.push(k);
        tr.x.push(pos[2 * j]);
        tr.y.push(pos[2 * j + 1]);
        track[j] = tr;
      }
      cellStart[m] = v;
      const ex = raw.estimate[2 * k];
      const ey = raw.estimate[2 * k + 1];
      frames[k] = {
        t: raw.t[k],
        ids, pos, tgt, bucket, cellStart, cell, track, trackIndex,
        light: [x0 + raw.light[2 * k] * q, y0 + raw.light[2 * k + 1] * q],
        estimate: ex === null || ey === null ? null : [x0 + ex * q, y0 + ey * q],
      };
    }
    const trackBuckets = PALETTE.map(() => []);
    for (const tr of tracks.values()) {
      tr.k = Int32Array.from(tr.k);
      tr.x = Float64Array.from(tr.x);
      tr.y = Float64Array.from(tr.y);
      // Drawing state of the trail layer (see drawTrails).
      Object.assign(tr, { generation: -1, next: 0, lx: NaN, ly: NaN });
      trackBuckets[tr.id % PALETTE.length].push(tr);
    }
    const sensors = new Float64Array(raw.sensors.length);
    for (let i = 0; i < raw.sensors.length; i += 2) {
      sensors[i] = x0 + raw.sensors[i] * q;
      sensors[i + 1] = y0 + raw.sensors[i + 1] * q;
    }
    const metrics = raw.metrics.map((s) => {
      const count = s.p.length / 2;
      const t = new Float64Array(count);
      const value = new Float64Array(count);
      for (let i = 0; i < count; i++) {
        t[i] = s.p[2 * i] === null ? NaN : s.p[2 * i];
        value[i] = s.p[2 * i + 1] === null ? NaN : s.p[2 * i + 1];
      }
      return { name: s.name, unit: s.unit, scale: s.scale, t, value };
    });
    return {
      index: runIndex,
      label: raw.label,
      region: raw.region,
      q,
      sensors,
      t: Float64Array.from(raw.t),
      frames,
      trackBuckets,
      metrics,
      colour: RUN_COLOURS[runIndex % RUN_COLOURS.length],
    };
  }

  // ----- the clock ---------------------------------------------------------------------

  let tMin = Infinity;
  let tMax = -Infinity;
  for (const run of runs) {
    if (run.t.length) {
      tMin = Math.min(tMin, run.t[0]);
      tMax = Math.max(tMax, run.t[run.t.length - 1]);
    }
    for (const s of run.metrics) {
      for (const t of s.t) {
        if (Number.isFinite(t)) {
          tMin = Math.min(tMin, t);
          tMax = Math.max(tMax, t);
        }
      }
    }
  }
  if (!Number.isFinite(tMin)) {
    tMin = 0;
    tMax = 0;
  }
  /** Every frame time of every run, sorted, without repeats: the steps of Left/Right. */
  const allTimes = Float64Array.from(new Set(runs.flatMap((r) => Array.from(r.t)))).sort();

  const state = {
    t: tMin,
    playing: false,
    speed: 1,
    lastTickMs: null,
    tickPending: false,
    hoverId: null,
    layers: { cells: 'tint', trails: 'all', targets: true, ids: false },
    /** Shared by all runs: zoom factor and the view centre as a fraction of the region. */
    view: { zoom: 1, u: 0.5, v: 0.5 },
    /** Bumped whenever something other than the time changes what a canvas shows. */
    version: 0,
    /** Bumped when canvas sizes or the view change (where a metre lands in pixels). */
    geometryVersion: 0,
  };
  const stats = { framesDrawn: 0, chartDraws: 0, playTicks: 0 };

  /** Index of the last frame at or before `t`; the first frame before the run starts. */
  function frameIndexAt(run, t) {
    const ts = run.t;
    if (!ts.length) return -1;
    let lo = 0;
    let hi = ts.length - 1;
    if (t < ts[0]) return 0;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (ts[mid] <= t) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }

  // ----- page elements -----------------------------------------------------------------

  const byId = (id) => document.getElementById(id);
  const runsElement = byId('runs');
  const chartsElement = byId('charts');
  const slider = byId('time');
  const timeLabel = byId('time-label');
  const playButton = byId('play');
  const tooltip = byId('tooltip');

  slider.min = String(tMin);
  slider.max = String(tMax);
  slider.disabled = !(tMax > tMin);

  const panels = runs.map(makePanel);
  const charts = buildCharts();
  if (!runs.length) {
    const empty = document.createElement('p');
    empty.id = 'empty';
    empty.textContent = 'No runs to show.';
    runsElement.append(empty);
  }

  function makePanel(run) {
    const section = document.createElement('section');
    section.className = 'run';
    const heading = document.createElement('h2');
    const chip = document.createElement('span');
    chip.className = 'chip';
    chip.style.background = run.colour;
    heading.append(chip, document.createTextNode(run.label));
    const canvas = document.createElement('canvas');
    canvas.setAttribute('aria-label', `run ${run.label}`);
    const trailCanvas = document.createElement('canvas');
    const info = document.createElement('div');
    info.className = 'run-info';
    section.append(heading, canvas, info);
    runsElement.append(section);
    const panel = {
      run, canvas, info,
      ctx: canvas.getContext('2d', { alpha: false }),
      w: 0, h: 0, dpr: 1, key: '', drawn: null, drag: null,
      trailLayer: { canvas: trailCanvas, ctx: trailCanvas.getContext('2d'), key: '', k: -1, generation: 0 },
    };
    attachPanelPointer(panel);
    return panel;
  }

  // ----- canvas drawing ----------------------------------------------------------------

  /** World metres to canvas CSS px: `X = ox + x * s`, `Y = oy - y * s` (y up). */
  function transformOf(panel) {
    const [x0, y0, x1, y1] = panel.run.region;
    const rw = x1 - x0;
    const rh = y1 - y0;
    const s0 = Math.max(1e-9, Math.min((panel.w - 2 * MARGIN_PX) / rw, (panel.h - 2 * MARGIN_PX) / rh));
    const s = s0 * state.view.zoom;
    const cx = x0 + state.view.u * rw;
    const cy = y0 + state.view.v * rh;
    return { s, ox: panel.w / 2 - cx * s, oy: panel.h / 2 + cy * s };
  }

  /** Disc radius, CSS px: about a tenth of the mean spacing, 1.5 to 6 px. */
  function robotRadiusPx(run, count, s) {
    const [x0, y0, x1, y1] = run.region;
    const spacing = Math.sqrt(((x1 - x0) * (y1 - y0)) / Math.max(1, count)) * s;
    return Math.min(6, Math.max(1.5, 0.12 * spacing));
  }

  /** Draws a run's frame at the current time; skips the work when nothing changed. */
  function drawRun(panel) {
    const run = panel.run;
    const k = frameIndexAt(run, state.t);
    const key = `${k}|${state.version}`;
    if (panel.key === key) return;
    panel.key = key;
    const ctx = panel.ctx;
    const { s, ox, oy } = transformOf(panel);
    const X = (x) => ox + x * s;
    const Y = (y) => oy - y * s;
    ctx.setTransform(panel.dpr, 0, 0, panel.dpr, 0, 0);
    ctx.globalAlpha = 1;
    ctx.fillStyle = COLOUR.page;
    ctx.fillRect(0, 0, panel.w, panel.h);
    const [x0, y0, x1, y1] = run.region;
    ctx.fillStyle = COLOUR.region;
    ctx.fillRect(X(x0), Y(y1), (x1 - x0) * s, (y1 - y0) * s);
    ctx.strokeStyle = COLOUR.regionEdge;
    ctx.lineWidth = 1;
    ctx.strokeRect(X(x0), Y(y1), (x1 - x0) * s, (y1 - y0) * s);

    const frame = k >= 0 ? run.frames[k] : null;
    const r = frame ? robotRadiusPx(run, frame.ids.length, s) : 0;
    if (frame) {
      if (state.layers.cells !== 'off') drawCells(ctx, frame, X, Y, state.layers.cells === 'tint');
      if (state.layers.trails !== '0') drawTrails(panel, k, X, Y);
      if (state.layers.targets) drawTargets(ctx, frame, X, Y, r);
    }
    drawSensors(ctx, run.sensors, X, Y);
    if (frame) {
      drawRobots(ctx, frame, X, Y, r);
      drawLight(ctx, frame, X, Y);
      if (state.layers.ids && frame.ids.length <= 80) drawIds(ctx, frame, X, Y, r);
      if (state.hoverId !== null) drawHover(ctx, frame, X, Y, r);
    }
    panel.drawn = { k, s, ox, oy, r };
    stats.framesDrawn++;
    panel.info.textContent = frame
      ? `frame ${k + 1}/${run.t.length} \u00b7 t = ${frame.t.toFixed(3)} s \u00b7 ${frame.ids.length} robots`
        + (state.t < run.t[0] ? ' \u00b7 not started' : '')
      : 'no frames';
  }

  /** Appends cell `j` to the current path; false when it has fewer than `min` vertices. */
  function cellPath(ctx, frame, j, X, Y, min) {
    const { cellStart, cell } = frame;
    const a = cellStart[j];
    const e = cellStart[j + 1];
    if (e - a < min) return false;
    ctx.moveTo(X(cell[2 * a]), Y(cell[2 * a + 1]));
    for (let i = a + 1; i < e; i++) ctx.lineTo(X(cell[2 * i]), Y(cell[2 * i + 1]));
    ctx.closePath();
    return true;
  }

  function drawCells(ctx, frame, X, Y, tint) {
    const m = frame.ids.length;
    if (tint) {
      ctx.globalAlpha = 0.12;
      for (let b = 0; b < PALETTE.length; b++) {
        ctx.fillStyle = PALETTE[b];
        ctx.beginPath();
        let n = 0;
        for (let j = 0; j < m; j++) {
          if (frame.bucket[j] !== b || !cellPath(ctx, frame, j, X, Y, 3)) continue;
          if (++n % PATH_CHUNK === 0) {
            ctx.fill();
            ctx.beginPath();
          }
        }
        if (n % PATH_CHUNK !== 0) ctx.fill();
      }
      ctx.globalAlpha = 1;
    }
    ctx.strokeStyle = COLOUR.cellEdge;
    ctx.lineWidth = 0.75;
    ctx.beginPath();
    let n = 0;
    for (let j = 0; j < m; j++) {
      if (!cellPath(ctx, frame, j, X, Y, 2)) continue;
      if (++n % PATH_CHUNK === 0) {
        ctx.stroke();
        ctx.beginPath();
      }
    }
    if (n % PATH_CHUNK !== 0) ctx.stroke();
  }

  /**
   * The trails, kept in an off-screen layer per run. Playing forward with all trails only
   * adds the new segments; anything else (a step back, "last N frames", a new view) redraws
   * the layer. Trails are opaque lines in lightened robot colours (a translucent stroke
   * costs the software rasteriser several times more), and a point closer than 0.75 px to
   * the last one drawn is skipped (a settled swarm's trails are mostly such points). With
   * "all", robots that have left keep their trail: it is history.
   */
  function drawTrails(panel, k, X, Y) {
    const run = panel.run;
    const layer = panel.trailLayer;
    const mode = state.layers.trails;
    const limit = mode === 'all' ? Infinity : Number(mode);
    const key = `${state.geometryVersion}|${mode}`;
    const incremental = layer.key === key && limit === Infinity && k >= layer.k;
    const ctx = layer.ctx;
    if (!incremental) {
      if (layer.canvas.width !== panel.canvas.width || layer.canvas.height !== panel.canvas.height) {
        layer.canvas.width = panel.canvas.width;
        layer.canvas.height = panel.canvas.height;
      }
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.clearRect(0, 0, layer.canvas.width, layer.canvas.height);
      layer.generation++;
      layer.k = -1;
      layer.key = key;
    }
    if (k > layer.k) {
      ctx.setTransform(panel.dpr, 0, 0, panel.dpr, 0, 0);
      ctx.lineWidth = 1.25;
      ctx.lineJoin = 'bevel';
      const from = limit === Infinity ? 0 : k - limit;
      const minStep2 = 0.75 * 0.75;
      for (let b = 0; b < PALETTE.length; b++) {
        ctx.strokeStyle = TRAIL_COLOURS[b];
        ctx.beginPath();
        let segments = 0;
        for (const tr of run.trackBuckets[b]) {
          if (tr.generation !== layer.generation) {
            tr.generation = layer.generation;
            tr.next = lowerBound(tr.k, from);
            tr.lx = NaN;
            tr.ly = NaN;
          }
          // Whether the path's current point is this track's last drawn point.
          let pen = false;
          for (; tr.next < tr.k.length && tr.k[tr.next] <= k; tr.next++) {
            const i = tr.next;
            const x = X(tr.x[i]);
            const y = Y(tr.y[i]);
            // The first point, or a robot that left and came back: no line across the gap.
            if (i === 0 || tr.k[i] !== tr.k[i - 1] + 1 || Number.isNaN(tr.lx)) {
              pen = false;
            } else if ((x - tr.lx) * (x - tr.lx) + (y - tr.ly) * (y - tr.ly) < minStep2) {
              continue;
            } else {
              if (!pen) ctx.moveTo(tr.lx, tr.ly);
              ctx.lineTo(x, y);
              pen = true;
              segments++;
            }
            tr.lx = x;
            tr.ly = y;
          }
          if (segments >= TRAIL_CHUNK) {
            ctx.stroke();
            ctx.beginPath();
            segments = 0;
          }
        }
        if (segments) ctx.stroke();
      }
      layer.k = k;
    }
    panel.ctx.setTransform(1, 0, 0, 1, 0, 0);
    panel.ctx.drawImage(layer.canvas, 0, 0);
    panel.ctx.setTransform(panel.dpr, 0, 0, panel.dpr, 0, 0);
  }

  /** First index of the sorted `values` that is `>= x`. */
  function lowerBound(values, x) {
    let lo = 0;
    let hi = values.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (values[mid] < x) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }

  function drawTargets(ctx, frame, X, Y, r) {
    const { pos, tgt } = frame;
    const m = frame.ids.length;
    ctx.strokeStyle = COLOUR.targetLine;
    ctx.lineWidth = 0.75;
    ctx.beginPath();
    for (let j = 0; j < m; j++) {
      ctx.moveTo(X(pos[2 * j]), Y(pos[2 * j + 1]));
      ctx.lineTo(X(tgt[2 * j]), Y(tgt[2 * j + 1]));
      if ((j + 1) % PATH_CHUNK === 0) {
        ctx.stroke();
        ctx.beginPath();
      }
    }
    ctx.stroke();
    // A plus of two rectangles: rectangles are the rasteriser's cheapest shape.
    const a = Math.max(2, r);
    const w = 1.2;
    ctx.fillStyle = COLOUR.target;
    ctx.beginPath();
    for (let j = 0; j < m; j++) {
      const x = X(tgt[2 * j]);
      const y = Y(tgt[2 * j + 1]);
      ctx.rect(x - a, y - w / 2, 2 * a, w);
      ctx.rect(x - w / 2, y - a, w, 2 * a);
      if ((j + 1) % PATH_CHUNK === 0) {
        ctx.fill();
        ctx.beginPath();
      }
    }
    ctx.fill();
  }

  function drawSensors(ctx, sensors, X, Y) {
    ctx.beginPath();
    for (let i = 0; i < sensors.length; i += 2) {
      const x = X(sensors[i]);
      const y = Y(sensors[i + 1]);
      ctx.moveTo(x, y - 5);
      ctx.lineTo(x + 4.5, y + 3);
      ctx.lineTo(x - 4.5, y + 3);
      ctx.closePath();
    }
    ctx.fillStyle = COLOUR.sensor;
    ctx.fill();
  }

  function drawRobots(ctx, frame, X, Y, r) {
    const { pos, bucket } = frame;
    const m = frame.ids.length;
    for (let b = 0; b < PALETTE.length; b++) {
      ctx.beginPath();
      let any = false;
      for (let j = 0; j < m; j++) {
        if (bucket[j] !== b) continue;
        const x = X(pos[2 * j]);
        const y = Y(pos[2 * j + 1]);
        ctx.moveTo(x + r, y);
        ctx.arc(x, y, r, 0, 2 * Math.PI);
        any = true;
      }
      if (any) {
        ctx.fillStyle = PALETTE[b];
        ctx.fill();
      }
    }
    if (r >= 2.5) {
      ctx.strokeStyle = COLOUR.robotEdge;
      ctx.lineWidth = 0.75;
      ctx.beginPath();
      for (let j = 0; j < m; j++) {
        const x = X(pos[2 * j]);
        const y = Y(pos[2 * j + 1]);
        ctx.moveTo(x + r, y);
        ctx.arc(x, y, r, 0, 2 * Math.PI);
        if ((j + 1) % PATH_CHUNK === 0) {
          ctx.stroke();
          ctx.beginPath();
        }
      }
      ctx.stroke();
    }
  }

  function drawLight(ctx, frame, X, Y) {
    const lx = X(frame.light[0]);
    const ly = Y(frame.light[1]);
    if (frame.estimate) {
      const ex = X(frame.estimate[0]);
      const ey = Y(frame.estimate[1]);
      ctx.setLineDash([3, 3]);
      ctx.beginPath();
      ctx.moveTo(ex, ey);
      ctx.lineTo(lx, ly);
      ctx.strokeStyle = COLOUR.estimate;
      ctx.lineWidth = 1;
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.beginPath();
      ctx.arc(ex, ey, 9, 0, 2 * Math.PI);
      ctx.moveTo(ex - 14, ey);
      ctx.lineTo(ex - 5, ey);
      ctx.moveTo(ex + 5, ey);
      ctx.lineTo(ex + 14, ey);
      ctx.moveTo(ex, ey - 14);
      ctx.lineTo(ex, ey - 5);
      ctx.moveTo(ex, ey + 5);
      ctx.lineTo(ex, ey + 14);
      ctx.lineWidth = 2;
      ctx.stroke();
    }
    ctx.beginPath();
    for (let i = 0; i < 8; i++) {
      const a = (i * Math.PI) / 4;
      ctx.moveTo(lx + 9 * Math.cos(a), ly + 9 * Math.sin(a));
      ctx.lineTo(lx + 12 * Math.cos(a), ly + 12 * Math.sin(a));
    }
    ctx.strokeStyle = COLOUR.lightEdge;
    ctx.lineWidth = 1.5;
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(lx, ly, 6.5, 0, 2 * Math.PI);
    ctx.fillStyle = COLOUR.light;
    ctx.fill();
    ctx.stroke();
  }

  function drawIds(ctx, frame, X, Y, r) {
    ctx.font = '10px "DejaVu Sans", sans-serif';
    ctx.fillStyle = COLOUR.target;
    ctx.textBaseline = 'bottom';
    for (let j = 0; j < frame.ids.length; j++) {
      ctx.fillText(String(frame.ids[j]), X(frame.pos[2 * j]) + r + 1, Y(frame.pos[2 * j + 1]) - r);
    }
  }

  function drawHover(ctx, frame, X, Y, r) {
    const j = frame.ids.indexOf(state.hoverId);
    if (j < 0) return;
    const a = frame.cellStart[j];
    const e = frame.cellStart[j + 1];
    ctx.beginPath();
    if (e - a >= 2) {
      ctx.moveTo(X(frame.cell[2 * a]), Y(frame.cell[2 * a + 1]));
      for (let i = a + 1; i < e; i++) ctx.lineTo(X(frame.cell[2 * i]), Y(frame.cell[2 * i + 1]));
      ctx.closePath();
    }
    ctx.moveTo(X(frame.pos[2 * j]) + r + 4, Y(frame.pos[2 * j + 1]));
    ctx.arc(X(frame.pos[2 * j]), Y(frame.pos[2 * j + 1]), r + 4, 0, 2 * Math.PI);
    ctx.strokeStyle = COLOUR.hover;
    ctx.lineWidth = 2;
    ctx.stroke();
  }

  // ----- charts ------------------------------------------------------------------------

  /** One chart per metric name (and unit), a line per run that has it. */
  function buildCharts() {
    const byName = new Map();
    for (const run of runs) {
      for (const s of run.metrics) {
        const key = `${s.name}\u0000${s.unit}`;
        let chart = byName.get(key);
        if (!chart) {
          chart = { name: s.name, unit: s.unit, scale: s.scale, series: [] };
          byName.set(key, chart);
        }
        chart.series.push({ run, t: s.t, value: s.value });
      }
    }
    return Array.from(byName.values()).map(makeChart);
  }

  function makeChart(chart) {
    const box = document.createElement('figure');
    box.className = 'chart';
    box.style.margin = '0';
    const title = document.createElement('h3');
    title.textContent = chart.unit ? `${chart.name} [${chart.unit}]` : chart.name;
    if (chart.scale === 'log') title.textContent += ' (log)';
    const canvas = document.createElement('canvas');
    canvas.setAttribute('aria-label', `chart ${chart.name}; click to seek`);
    const readout = document.createElement('div');
    readout.className = 'readout';
    box.append(title, canvas, readout);
    chartsElement.append(box);
    Object.assign(chart, {
      box, canvas, readout,
      ctx: canvas.getContext('2d', { alpha: false }),
      layer: document.createElement('canvas'),
      w: 0, h: 0, dpr: 1, cursorX: null, yLo: 0, yHi: 1,
      plotX0: 0, plotX1: 1, plotY0: 0, plotY1: 1,
    });
    const seekFromPointer = (event) => {
      const rect = canvas.getBoundingClientRect();
      setTime(chartTimeAt(chart, event.clientX - rect.left));
    };
    canvas.addEventListener('click', seekFromPointer);
    canvas.addEventListener('pointerdown', (event) => {
      canvas.setPointerCapture(event.pointerId);
      seekFromPointer(event);
    });
    canvas.addEventListener('pointermove', (event) => {
      if (event.buttons & 1) seekFromPointer(event);
    });
    return chart;
  }

  function chartX(chart, t) {
    const span = tMax - tMin || 1;
    return chart.plotX0 + ((t - tMin) / span) * (chart.plotX1 - chart.plotX0);
  }

  function chartTimeAt(chart, x) {
    const f = (x - chart.plotX0) / (chart.plotX1 - chart.plotX0);
    return tMin + Math.min(1, Math.max(0, f)) * (tMax - tMin);
  }

  function chartAxisValue(chart, v) {
    if (chart.scale === 'log') return v > 0 ? Math.log10(v) : NaN;
    return v;
  }

  function chartY(chart, v) {
    const a = chartAxisValue(chart, v);
    const f = (a - chart.yLo) / (chart.yHi - chart.yLo || 1);
    return chart.plotY1 - f * (chart.plotY1 - chart.plotY0);
  }

  /** Ticks at 1, 2 or 5 times a power of ten, about `count` of them in [lo, hi]. */
  function niceTicks(lo, hi, count) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / count;
    const power = 10 ** Math.floor(Math.log10(raw));
    const step = [1, 2, 5, 10].map((m) => m * power).find((x) => x >= raw) || 10 * power;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }

  function formatValue(v) {
    if (!Number.isFinite(v)) return '\u2013';
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
    return Number(v.toPrecision(4)).toString();
  }

  /** The chart's axes, grid and lines into its off-screen layer (redrawn on resize). */
  function drawChartLayer(chart) {
    const layer = chart.layer;
    layer.width = Math.round(chart.w * chart.dpr);
    layer.height = Math.round(chart.h * chart.dpr);
    const ctx = layer.getContext('2d', { alpha: false });
    ctx.setTransform(chart.dpr, 0, 0, chart.dpr, 0, 0);
    ctx.fillStyle = COLOUR.page;
    ctx.fillRect(0, 0, chart.w, chart.h);
    chart.plotX0 = CHART_PAD.left;
    chart.plotX1 = chart.w - CHART_PAD.right;
    chart.plotY0 = CHART_PAD.top;
    chart.plotY1 = chart.h - CHART_PAD.bottom;
    let lo = Infinity;
    let hi = -Infinity;
    for (const s of chart.series) {
      for (let i = 0; i < s.value.length; i++) {
        const a = chartAxisValue(chart, s.value[i]);
        if (Number.isFinite(a) && Number.isFinite(s.t[i])) {
          lo = Math.min(lo, a);
          hi = Math.max(hi, a);
        }
      }
    }
    if (!Number.isFinite(lo)) {
      lo = 0;
      hi = 1;
    }
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) {
      lo -= chart.scale === 'log' ? 0.5 : Math.max(0.5, Math.abs(lo) * 0.1);
      hi += chart.scale === 'log' ? 0.5 : Math.max(0.5, Math.abs(hi) * 0.1);
    }
    const pad = 0.06 * (hi - lo);
    chart.yLo = lo - pad;
    chart.yHi = hi + pad;

    ctx.font = '10px "DejaVu Sans", sans-serif';
    ctx.lineWidth = 1;
    ctx.strokeStyle = COLOUR.grid;
    ctx.fillStyle = COLOUR.axis;
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    const yTicks = chart.scale === 'log'
      ? (() => {
        const first = Math.ceil(chart.yLo);
        const last = Math.floor(chart.yHi);
        const every = Math.max(1, Math.ceil((last - first + 1) / 5));
        const out = [];
        for (let e = first; e <= last; e += every) out.push(e);
        return out.length ? out : [chart.yLo + (chart.yHi - chart.yLo) / 2];
      })()
      : niceTicks(chart.yLo, chart.yHi, 4);
    for (const a of yTicks) {
      const f = (a - chart.yLo) / (chart.yHi - chart.yLo);
      const y = Math.round(chart.plotY1 - f * (chart.plotY1 - chart.plotY0)) + 0.5;
      ctx.beginPath();
      ctx.moveTo(chart.plotX0, y);
      ctx.lineTo(chart.plotX1, y);
      ctx.stroke();
      const label = chart.scale === 'log'
        ? (Number.isInteger(a) ? `1e${a}` : formatValue(10 ** a))
        : formatValue(a);
      ctx.fillText(label, chart.plotX0 - 4, y);
    }
    ctx.textAlign = 'center';
    ctx.textBaseline = 'top';
    for (const t of niceTicks(tMin, tMax, 5)) {
      const x = Math.round(chartX(chart, t)) + 0.5;
      ctx.beginPath();
      ctx.moveTo(x, chart.plotY0);
      ctx.lineTo(x, chart.plotY1);
      ctx.stroke();
      const label = `${formatValue(t)} s`;
      const half = ctx.measureText(label).width / 2;
      ctx.fillText(label, Math.min(chart.w - half - 1, Math.max(half + 1, x)), chart.plotY1 + 3);
    }
    ctx.strokeStyle = COLOUR.axis;
    ctx.strokeRect(chart.plotX0 + 0.5, chart.plotY0 + 0.5, chart.plotX1 - chart.plotX0 - 1, chart.plotY1 - chart.plotY0 - 1);

    ctx.save();
    ctx.beginPath();
    ctx.rect(chart.plotX0, chart.plotY0, chart.plotX1 - chart.plotX0, chart.plotY1 - chart.plotY0);
    ctx.clip();
    ctx.lineWidth = 1.5;
    ctx.lineJoin = 'round';
    for (const s of chart.series) {
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < s.value.length; i++) {
        const y = chartY(chart, s.value[i]);
        if (!Number.isFinite(y) || !Number.isFinite(s.t[i])) {
          pen = false;
          continue;
        }
        const x = chartX(chart, s.t[i]);
        if (pen) ctx.lineTo(x, y);
        else ctx.moveTo(x, y);
        pen = true;
      }
      ctx.strokeStyle = s.run.colour;
      ctx.stroke();
    }
    ctx.restore();
  }

  /** The last finite value at or before `t`, or NaN. */
  function seriesValueAt(s, t) {
    let lo = 0;
    let hi = s.t.length - 1;
    let found = -1;
    while (lo <= hi) {
      const mid = (lo + hi) >> 1;
      if (s.t[mid] <= t) {
        found = mid;
        lo = mid + 1;
      } else hi = mid - 1;
    }
    // NaN times (gaps) break the order only locally; walk back to a finite value.
    while (found >= 0 && !Number.isFinite(s.value[found])) found--;
    return found >= 0 ? s.value[found] : NaN;
  }

  /** The layer, then the cursor at the current time and a dot per line. */
  function drawChartCursor(chart) {
    const ctx = chart.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(chart.layer, 0, 0);
    ctx.setTransform(chart.dpr, 0, 0, chart.dpr, 0, 0);
    // A 2 px bar on whole pixels: [x - 1, x + 1) with x rounded.
    const x = Math.round(chartX(chart, state.t));
    ctx.fillStyle = COLOUR.cursor;
    ctx.fillRect(x - 1, chart.plotY0, 2, chart.plotY1 - chart.plotY0);
    chart.cursorX = x - 0.5;
    const parts = [];
    for (const s of chart.series) {
      const v = seriesValueAt(s, state.t);
      parts.push(`<b style="color:${s.run.colour}">${escapeHtml(s.run.label)}</b> ${formatValue(v)}`);
      const y = chartY(chart, v);
      if (Number.isFinite(y)) {
        ctx.beginPath();
        ctx.arc(x, y, 3, 0, 2 * Math.PI);
        ctx.fillStyle = s.run.colour;
        ctx.fill();
      }
    }
    chart.readout.innerHTML = parts.join(' &nbsp; ');
    stats.chartDraws++;
  }

  function escapeHtml(text) {
    return text.replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
  }

  // ----- layout and rendering ----------------------------------------------------------

  function sizeCanvas(canvas, w, h) {
    const dpr = window.devicePixelRatio || 1;
    canvas.style.width = `${w}px`;
    canvas.style.height = `${h}px`;
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
    return dpr;
  }

  function layout() {
    const gap = 12;
    const count = Math.max(1, panels.length);
    const width = runsElement.clientWidth;
    const top = runsElement.getBoundingClientRect().top + window.scrollY;
    const maxH = Math.max(220, window.innerHeight - top - 48);
    for (const panel of panels) {
      const [x0, y0, x1, y1] = panel.run.region;
      const aspect = (y1 - y0) / (x1 - x0);
      let w = Math.floor((width - gap * (count - 1)) / count) - 2;
      let h = (w - 2 * MARGIN_PX) * aspect + 2 * MARGIN_PX;
      if (h > maxH) {
        h = maxH;
        w = (h - 2 * MARGIN_PX) / aspect + 2 * MARGIN_PX;
      }
      panel.w = Math.max(140, Math.floor(w));
      panel.h = Math.max(120, Math.floor(h));
      panel.dpr = sizeCanvas(panel.canvas, panel.w, panel.h);
    }
    const side = getComputedStyle(chartsElement).flexDirection === 'column';
    const chartsWidth = chartsElement.clientWidth;
    const columns = side ? 1 : Math.max(1, Math.min(charts.length, Math.floor(chartsWidth / 300)));
    for (const chart of charts) {
      chart.w = Math.max(200, Math.floor((chartsWidth - 10 * (columns - 1)) / columns));
      chart.h = CHART_H_PX;
      chart.box.style.width = `${chart.w}px`;
      chart.dpr = sizeCanvas(chart.canvas, chart.w, chart.h);
      drawChartLayer(chart);
    }
    state.geometryVersion++;
    state.version++;
    render();
  }

  /** Draws everything for the current time, now. */
  function render() {
    for (const panel of panels) drawRun(panel);
    for (const chart of charts) drawChartCursor(chart);
    timeLabel.textContent = `t = ${state.t.toFixed(3)} s`;
  }

  function setTime(t) {
    state.t = Math.min(tMax, Math.max(tMin, t));
    slider.value = String(state.t);
    render();
  }

  /** Moves `delta` frames along the union of every run's frame times, and pauses. */
  function stepFrames(delta) {
    setPlaying(false);
    if (!allTimes.length) return;
    const eps = 1e-9 * Math.max(1, Math.abs(tMax));
    let i = -1;
    while (i + 1 < allTimes.length && allTimes[i + 1] <= state.t + eps) i++;
    let next;
    if (delta > 0) next = i + delta;
    else next = (i >= 0 && state.t > allTimes[i] + eps) ? i + delta + 1 : i + delta;
    setTime(allTimes[Math.min(allTimes.length - 1, Math.max(0, next))]);
  }

  function setPlaying(on) {
    if (on === state.playing) return;
    if (on && state.t >= tMax) setTime(tMin);
    state.playing = on && tMax > tMin;
    state.lastTickMs = null;
    playButton.textContent = state.playing ? 'Pause' : 'Play';
    playButton.setAttribute('aria-pressed', String(state.playing));
    if (state.playing) scheduleTick();
  }

  /**
   * The next play tick: on the next animation frame, or after TICK_FALLBACK_MS when no
   * frame comes (a background tab, or headless Chromium under virtual time, which may
   * produce no frames at all).
   */
  function scheduleTick() {
    if (state.tickPending) return;
    state.tickPending = true;
    let frame = 0;
    let timer = 0;
    const fire = () => {
      if (!state.tickPending) return;
      state.tickPending = false;
      cancelAnimationFrame(frame);
      clearTimeout(timer);
      tick(performance.now());
    };
    frame = requestAnimationFrame(fire);
    timer = setTimeout(fire, TICK_FALLBACK_MS);
  }

  function tick(nowMs) {
    if (!state.playing) return;
    const dtS = state.lastTickMs === null ? 0 : Math.min(MAX_TICK_S, (nowMs - state.lastTickMs) / 1000);
    state.lastTickMs = nowMs;
    stats.playTicks++;
    const t = state.t + dtS * state.speed;
    setTime(t);
    if (t >= tMax) setPlaying(false);
    else scheduleTick();
  }

  // ----- input -------------------------------------------------------------------------

  slider.addEventListener('input', () => setTime(Number(slider.value)));
  playButton.addEventListener('click', () => setPlaying(!state.playing));
  byId('prev').addEventListener('click', () => stepFrames(-1));
  byId('next').addEventListener('click', () => stepFrames(1));
  byId('speed').addEventListener('change', (e) => {
    state.speed = Number(e.target.value);
  });
  const layerChanged = () => {
    state.version++;
    render();
  };
  const viewChanged = () => {
    state.geometryVersion++;
    layerChanged();
  };
  byId('cells').addEventListener('change', (e) => {
    state.layers.cells = e.target.value;
    layerChanged();
  });
  byId('trails').addEventListener('change', (e) => {
    state.layers.trails = e.target.value;
    layerChanged();
  });
  byId('show-targets').addEventListener('change', (e) => {
    state.layers.targets = e.target.checked;
    layerChanged();
  });
  byId('show-ids').addEventListener('change', (e) => {
    state.layers.ids = e.target.checked;
    layerChanged();
  });

  document.addEventListener('keydown', (event) => {
    const target = event.target;
    if (target instanceof HTMLSelectElement) return;
    if (event.altKey || event.ctrlKey || event.metaKey) return;
    switch (event.key) {
      case 'ArrowRight':
        stepFrames(event.shiftKey ? 10 : 1);
        break;
      case 'ArrowLeft':
        stepFrames(event.shiftKey ? -10 : -1);
        break;
      case 'Home':
        setPlaying(false);
        setTime(tMin);
        break;
      case 'End':
        setPlaying(false);
        setTime(tMax);
        break;
      case ' ':
        // A focused button already acts on Space; do not toggle twice.
        if (target instanceof HTMLButtonElement) return;
        setPlaying(!state.playing);
        break;
      default:
        return;
    }
    event.preventDefault();
  });

  function attachPanelPointer(panel) {
    const canvas = panel.canvas;
    const local = (event) => {
      const rect = canvas.getBoundingClientRect();
      return [event.clientX - rect.left, event.clientY - rect.top];
    };
    canvas.addEventListener('wheel', (event) => {
      event.preventDefault();
      const [px, py] = local(event);
      const before = transformOf(panel);
      const wx = (px - before.ox) / before.s;
      const wy = (before.oy - py) / before.s;
      const zoom = Math.min(500, Math.max(0.5, state.view.zoom * Math.exp(-event.deltaY * 0.0015)));
      const s = (before.s / state.view.zoom) * zoom;
      const [x0, y0, x1, y1] = panel.run.region;
      state.view = {
        zoom,
        u: (wx - (px - panel.w / 2) / s - x0) / (x1 - x0),
        v: (wy + (py - panel.h / 2) / s - y0) / (y1 - y0),
      };
      viewChanged();
    }, { passive: false });
    canvas.addEventListener('pointerdown', (event) => {
      if (event.button !== 0) return;
      canvas.setPointerCapture(event.pointerId);
      panel.drag = { xy: local(event), view: { ...state.view } };
    });
    canvas.addEventListener('pointerup', () => {
      panel.drag = null;
    });
    canvas.addEventListener('pointermove', (event) => {
      const [px, py] = local(event);
      if (panel.drag) {
        const { s } = transformOf(panel);
        const [x0, y0, x1, y1] = panel.run.region;
        state.view = {
          zoom: panel.drag.view.zoom,
          u: panel.drag.view.u - (px - panel.drag.xy[0]) / s / (x1 - x0),
          v: panel.drag.view.v + (py - panel.drag.xy[1]) / s / (y1 - y0),
        };
        viewChanged();
        return;
      }
      hoverAt(panel, px, py, event.clientX, event.clientY);
    });
    canvas.addEventListener('pointerleave', () => {
      tooltip.hidden = true;
      if (state.hoverId !== null) {
        state.hoverId = null;
        layerChanged();
      }
    });
    canvas.addEventListener('dblclick', () => {
      state.view = { zoom: 1, u: 0.5, v: 0.5 };
      viewChanged();
    });
  }

  /** The nearest robot within reach of the pointer: highlight it in every run, show its numbers. */
  function hoverAt(panel, px, py, clientX, clientY) {
    const d = panel.drawn;
    const frame = d && d.k >= 0 ? panel.run.frames[d.k] : null;
    let best = -1;
    let bestD2 = Math.max(8, d ? d.r + 3 : 8) ** 2;
    if (frame) {
      for (let j = 0; j < frame.ids.length; j++) {
        const dx = d.ox + frame.pos[2 * j] * d.s - px;
        const dy = d.oy - frame.pos[2 * j + 1] * d.s - py;
        const d2 = dx * dx + dy * dy;
        if (d2 < bestD2) {
          bestD2 = d2;
          best = j;
        }
      }
    }
    const id = best >= 0 ? frame.ids[best] : null;
    if (id !== state.hoverId) {
      state.hoverId = id;
      layerChanged();
    }
    if (best < 0) {
      tooltip.hidden = true;
      return;
    }
    const f4 = (v) => v.toFixed(4);
    const x = frame.pos[2 * best];
    const y = frame.pos[2 * best + 1];
    const gx = frame.tgt[2 * best];
    const gy = frame.tgt[2 * best + 1];
    tooltip.textContent = [
      `${panel.run.label}: robot ${id}`,
      `position (${f4(x)}, ${f4(y)}) m`,
      `target   (${f4(gx)}, ${f4(gy)}) m`,
      `|p - target| ${f4(Math.hypot(gx - x, gy - y))} m`,
      `cell ${frame.cellStart[best + 1] - frame.cellStart[best]} vertices`,
    ].join('\n');
    tooltip.style.left = `${clientX + 14}px`;
    tooltip.style.top = `${clientY + 14}px`;
    tooltip.hidden = false;
  }

  window.addEventListener('resize', layout);

  // ----- start -------------------------------------------------------------------------

  // Tinted cells cost the software rasteriser about as much as their edges; a dense swarm
  // starts with edges only.
  const robotsMax = Math.max(0, ...runs.flatMap((r) => r.frames.map((f) => f.ids.length)));
  state.layers.cells = robotsMax > DENSE_ROBOTS ? 'edges' : 'tint';
  byId('cells').value = state.layers.cells;
  state.t = hash.t === null ? tMin : Math.min(tMax, Math.max(tMin, hash.t));
  slider.value = String(state.t);
  layout();
  const startup = { parse_and_decode_ms: decodedMs - startMs, first_render_ms: performance.now() - decodedMs };
  // Headless Chromium's virtual time (--virtual-time-budget) stops the page's clocks inside
  // every task after the first, so the draw times are taken now, in the page's first script
  // run, where performance.now() is the real clock.
  const drawTimes = hash.selftest ? measureDraws() : null;
  if (hash.selftest) runSelfTest();

  // ----- self-test (#selftest) ---------------------------------------------------------
  //
  // Drives the page as a user would (slider input events, key presses, clicks on the play
  // button and a chart, the layer controls) and writes what the page then shows, read from
  // its own state and its canvases' pixels, as JSON into <pre id="selftest-result">. The
  // browser tests judge those numbers against the runs they rendered.

  async function runSelfTest() {
    const out = byId('selftest-result');
    const result = { status: 'running' };
    const write = () => {
      out.textContent = JSON.stringify(result);
      out.dataset.status = result.status;
    };
    write();
    const step = (name) => {
      result.step = name;
      write();
    };
    try {
      result.startup = startup;
      result.draw_ms = drawTimes;
      await delay(0);
      result.runs = runs.map((run) => ({
        label: run.label,
        frames: run.t.length,
        robots_per_frame: run.frames.map((f) => f.ids.length),
        t_first: run.t.length ? run.t[0] : null,
        t_last: run.t.length ? run.t[run.t.length - 1] : null,
      }));
      result.title = document.title;
      result.heading = document.querySelector('h1').textContent;
      result.t_range = [tMin, tMax];
      result.frame_times = Array.from(allTimes);
      result.canvases = panels.map((p) => ({ css_w: p.w, css_h: p.h, dpr: p.dpr, px_w: p.canvas.width, px_h: p.canvas.height }));
      result.charts = charts.map((c) => ({ name: c.name, unit: c.unit, scale: c.scale, lines: c.series.length, plot_x: [c.plotX0, c.plotX1] }));
      const probeId = runs.length && runs[0].frames.length && runs[0].frames[0].ids.length
        ? runs[0].frames[0].ids[0] : null;
      result.probe_id = probeId;

      step('initial');
      setTime(tMin);
      result.initial = snapshot(probeId);

      step('slider');
      // The slider, moved to the middle the way a drag would: value, then an input event.
      const tMid = tMin + 0.5 * (tMax - tMin);
      slider.value = String(tMid);
      slider.dispatchEvent(new Event('input', { bubbles: true }));
      result.slider_set_to = tMid;
      result.after_slider = snapshot(probeId);
      result.layers = layerProbe(probeId);

      step('hover-zoom');
      result.pointer = pointerProbe(probeId);
      step('keys');
      document.body.dispatchEvent(new KeyboardEvent('keydown', { key: 'ArrowRight', bubbles: true, cancelable: true }));
      result.after_key_right = snapshot(probeId);
      document.body.dispatchEvent(new KeyboardEvent('keydown', { key: 'ArrowLeft', bubbles: true, cancelable: true }));
      result.after_key_left = snapshot(probeId);

      step('chart-click');
      if (charts.length) {
        const chart = charts[0];
        const rect = chart.canvas.getBoundingClientRect();
        const fraction = 0.25;
        const x = chart.plotX0 + fraction * (chart.plotX1 - chart.plotX0);
        chart.canvas.dispatchEvent(new MouseEvent('click', {
          bubbles: true,
          clientX: rect.left + x,
          clientY: rect.top + (chart.plotY0 + chart.plotY1) / 2,
        }));
        result.chart_click = { chart: chart.name, fraction, plot_width_px: chart.plotX1 - chart.plotX0 };
        result.after_chart_click = snapshot(probeId);
      }

      step('play');
      // Play: from the start, through the play button; wait for animation frames.
      setTime(tMin);
      const play = { t_before: state.t, label_before: playButton.textContent };
      const ticks0 = stats.playTicks;
      playButton.click();
      play.label_playing = playButton.textContent;
      play.playing = state.playing;
      step('play-wait');
      // Until the clock has carried run 0 past its first frame.
      const firstFrame = runs.length ? frameIndexAt(runs[0], play.t_before) : 0;
      // A clock that cannot run (no frames, or one instant) does not start playing.
      play.advanced = state.playing && await waitFor(() => stats.playTicks - ticks0 >= 3
        && state.t > play.t_before
        && (runs[0].t.length < 2 || frameIndexAt(runs[0], state.t) > firstFrame), 20000);
      play.ticks = stats.playTicks - ticks0;
      play.t_playing = state.t;
      play.snapshot = snapshot(probeId);
      step('pause');
      playButton.click();
      play.label_paused = playButton.textContent;
      play.t_paused = state.t;
      await delay(300);
      play.t_after_pause_wait = state.t;
      result.play = play;

      result.frames_drawn = stats.framesDrawn;
      result.chart_draws = stats.chartDraws;
      result.status = 'done';
    } catch (error) {
      result.status = 'error';
      result.error = `${error && error.stack ? error.stack : error}`;
    }
    write();
  }

  function delay(ms) {
    return new Promise((resolve) => setTimeout(resolve, ms));
  }

  /**
   * Resolves true once `condition()` holds, false after `timeoutMs` of timers (timers, not
   * animation frames: under virtual time there may be none).
   */
  async function waitFor(condition, timeoutMs) {
    const stepMs = 20;
    for (let waited = 0; !condition(); waited += stepMs) {
      if (waited > timeoutMs) return false;
      await delay(stepMs);
    }
    return true;
  }

  function readPixel(target, x, y) {
    const px = Math.min(target.canvas.width - 1, Math.max(0, Math.floor(x * target.dpr)));
    const py = Math.min(target.canvas.height - 1, Math.max(0, Math.floor(y * target.dpr)));
    return Array.from(target.ctx.getImageData(px, py, 1, 1).data);
  }

  function hexToRgb(hex) {
    const n = parseInt(hex.slice(1), 16);
    return [(n >> 16) & 255, (n >> 8) & 255, n & 255];
  }

  /** What the page shows now: time, slider, and per run the frame and the probe robot. */
  function snapshot(probeId) {
    return {
      t: state.t,
      time_label: timeLabel.textContent,
      slider_value: Number(slider.value),
      playing: state.playing,
      runs: panels.map((panel) => {
        const d = panel.drawn;
        const frame = d && d.k >= 0 ? panel.run.frames[d.k] : null;
        let robot = null;
        if (frame && probeId !== null) {
          const j = frame.ids.indexOf(probeId);
          if (j >= 0) {
            const x = frame.pos[2 * j];
            const y = frame.pos[2 * j + 1];
            const px = d.ox + x * d.s;
            const py = d.oy - y * d.s;
            robot = {
              id: probeId, x, y, px, py, radius_px: d.r,
              rgba: readPixel(panel, px, py),
              expected_rgb: hexToRgb(PALETTE[frame.bucket[j]]),
            };
          }
        }
        let light = null;
        if (frame) {
          const lx = d.ox + frame.light[0] * d.s;
          const ly = d.oy - frame.light[1] * d.s;
          light = { x: frame.light[0], y: frame.light[1], rgba: readPixel(panel, lx, ly), expected_rgb: hexToRgb(COLOUR.light) };
        }
        return {
          k: d ? d.k : -1,
          frame_t: frame ? frame.t : null,
          robots_drawn: frame ? frame.ids.length : 0,
          robot,
          light,
          info: panel.info.textContent,
          background_rgba: readPixel(panel, 1, 1),
        };
      }),
      charts: charts.map((chart) => ({
        name: chart.name,
        cursor_x: chart.cursorX,
        cursor_rgba: readPixel(chart, chart.cursorX, chart.plotY0 + 1),
        cursor_expected_rgb: hexToRgb(COLOUR.cursor),
        readout: chart.readout.textContent,
      })),
      frames_drawn: stats.framesDrawn,
    };
  }

  /**
   * The pointer on run 0's canvas: hovering the probe robot shows its tooltip; a wheel turn
   * over the region's centre zooms (the robot moves away from the centre on screen); a
   * double-click resets the view.
   */
  function pointerProbe(probeId) {
    const panel = panels[0];
    if (!panel || probeId === null || !panel.drawn || panel.drawn.k < 0) return null;
    const canvas = panel.canvas;
    const rect = canvas.getBoundingClientRect();
    const robotPx = () => {
      const d = panel.drawn;
      const frame = panel.run.frames[d.k];
      const j = frame.ids.indexOf(probeId);
      return [d.ox + frame.pos[2 * j] * d.s, d.oy - frame.pos[2 * j + 1] * d.s];
    };
    const at = (x, y) => ({ bubbles: true, clientX: rect.left + x, clientY: rect.top + y });
    const out = {};
    const [rx, ry] = robotPx();
    canvas.dispatchEvent(new PointerEvent('pointermove', at(rx, ry)));
    out.hover_id = state.hoverId;
    out.tooltip_shown = !tooltip.hidden;
    out.tooltip = tooltip.textContent;
    canvas.dispatchEvent(new PointerEvent('pointerleave', at(-1, -1)));
    out.hover_id_after_leave = state.hoverId;
    out.tooltip_shown_after_leave = !tooltip.hidden;

    const centre = [panel.w / 2, panel.h / 2];
    out.centre_px = centre;
    out.robot_px_before = robotPx();
    canvas.dispatchEvent(new WheelEvent('wheel', { ...at(centre[0], centre[1]), deltaY: -400, cancelable: true }));
    out.zoom = state.view.zoom;
    out.robot_px_zoomed = robotPx();
    canvas.dispatchEvent(new MouseEvent('dblclick', at(centre[0], centre[1])));
    out.zoom_after_reset = state.view.zoom;
    out.robot_px_after_reset = robotPx();
    return out;
  }

  /**
   * Each layer control off and on again, through its own input, with the pixel at a point
   * that layer must paint: the trail between the probe robot's last two positions, a point
   * inside its cell, its target. A layer that draws there changes the pixel.
   */
  function layerProbe(probeId) {
    const panel = panels[0];
    if (!panel || probeId === null) return null;
    const d = panel.drawn;
    if (!d || d.k < 0) return null;
    const frame = panel.run.frames[d.k];
    const j = frame.ids.indexOf(probeId);
    if (j < 0) return null;
    const toPx = (x, y) => [d.ox + x * d.s, d.oy - y * d.s];
    const x = frame.pos[2 * j];
    const y = frame.pos[2 * j + 1];
    const points = {};
    // The newest trail segment whose midpoint lies clear of the robot's own disc.
    const tr = frame.track[j];
    const [rx, ry] = toPx(x, y);
    for (let i = frame.trackIndex[j]; i > 0; i--) {
      if (tr.k[i] !== tr.k[i - 1] + 1) break;
      const mid = toPx((tr.x[i] + tr.x[i - 1]) / 2, (tr.y[i] + tr.y[i - 1]) / 2);
      if (Math.hypot(mid[0] - rx, mid[1] - ry) > d.r + 4) {
        points.trails = mid;
        break;
      }
    }
    const a = frame.cellStart[j];
    if (frame.cellStart[j + 1] - a >= 3) {
      points.cells = toPx(x + 0.6 * (frame.cell[2 * a] - x), y + 0.6 * (frame.cell[2 * a + 1] - y));
    }
    points.targets = toPx(frame.tgt[2 * j], frame.tgt[2 * j + 1]);
    const trailsMode = byId('trails').value;
    const cellsMode = byId('cells').value;
    const controls = {
      trails: [byId('trails'), (el, on) => { el.value = on ? trailsMode : '0'; }],
      cells: [byId('cells'), (el, on) => { el.value = on ? cellsMode : 'off'; }],
      targets: [byId('show-targets'), (el, on) => { el.checked = on; }],
    };
    const out = {};
    for (const [name, xy] of Object.entries(points)) {
      const [el, set] = controls[name];
      const read = () => readPixel(panel, xy[0], xy[1]);
      const on = read();
      set(el, false);
      el.dispatchEvent(new Event('change', { bubbles: true }));
      const off = read();
      set(el, true);
      el.dispatchEvent(new Event('change', { bubbles: true }));
      out[name] = { px: xy, on_rgba: on, off_rgba: off, on_again_rgba: read() };
    }
    return out;
  }

  /**
   * Draw time per frame: each run's every frame drawn (the canvas commands, then a
   * one-pixel read that makes the browser rasterise them), and whole renders (every
   * canvas and chart) at up to 100 frame times.
   */
  function measureDraws() {
    const summary = (samples) => {
      const sorted = samples.slice().sort((p, q) => p - q);
      const at = (f) => sorted[Math.min(sorted.length - 1, Math.floor(f * sorted.length))];
      return {
        count: samples.length,
        mean: samples.reduce((p, q) => p + q, 0) / Math.max(1, samples.length),
        median: sorted.length ? at(0.5) : null,
        p95: sorted.length ? at(0.95) : null,
        max: sorted.length ? sorted[sorted.length - 1] : null,
      };
    };
    const drawMs = (panel, k) => {
      state.t = panel.run.t[k];
      panel.key = '';
      const start = performance.now();
      drawRun(panel);
      panel.ctx.getImageData(0, 0, 1, 1);
      return performance.now() - start;
    };
    // Seeking: frame `k` from scratch (the trail layer redrawn), the fastest of `repeats`
    // draws, since other processes on the machine only ever add time.
    const seekMs = (panel, k, repeats) => {
      let best = Infinity;
      for (let r = 0; r < repeats; r++) {
        panel.trailLayer.key = '';
        best = Math.min(best, drawMs(panel, k));
      }
      return best;
    };
    // Playing: every frame after the one before (the trail layer only extended), the
    // fastest of `repeats` passes per frame.
    const playMs = (panel, repeats) => {
      const best = new Array(panel.run.t.length).fill(Infinity);
      for (let r = 0; r < repeats; r++) {
        panel.trailLayer.key = '';
        for (let k = 0; k < panel.run.t.length; k++) best[k] = Math.min(best[k], drawMs(panel, k));
      }
      return best;
    };
    const perRun = panels.map((panel) => {
      const seek = [];
      let robots = 0;
      let cellVertices = 0;
      for (let k = 0; k < panel.run.t.length; k++) {
        seek.push(seekMs(panel, k, DRAW_REPEATS));
        robots = Math.max(robots, panel.run.frames[k].ids.length);
        cellVertices = Math.max(cellVertices, panel.run.frames[k].cell.length / 2);
      }
      return {
        label: panel.run.label,
        robots_max: robots,
        cell_vertices_max: cellVertices,
        canvas_px: [panel.canvas.width, panel.canvas.height],
        cells: state.layers.cells,
        trails: state.layers.trails,
        play: summary(playMs(panel, DRAW_REPEATS)),
        seek: summary(seek),
      };
    });
    // Run 0, seeking to up to 10 of its frames with layers changed: what each layer costs.
    const byLayers = {};
    const saved = { ...state.layers };
    const variants = {
      all: {},
      cells_tint: { cells: 'tint' },
      cells_edges: { cells: 'edges' },
      no_cells: { cells: 'off' },
      no_trails: { trails: '0' },
      trails_last_20: { trails: '20' },
      no_targets: { targets: false },
      robots_light_sensors_only: { cells: 'off', trails: '0', targets: false },
    };
    if (panels.length) {
      // Interleaved (every variant at one frame, then the next frame), so that a burst of
      // load elsewhere on the machine hits all variants alike.
      const panel = panels[0];
      const every = Math.max(1, Math.ceil(panel.run.t.length / 10));
      const sums = {};
      let count = 0;
      for (let k = 0; k < panel.run.t.length; k += every) {
        for (const [name, change] of Object.entries(variants)) {
          Object.assign(state.layers, saved, change);
          sums[name] = (sums[name] || 0) + seekMs(panel, k, DRAW_REPEATS);
        }
        count++;
      }
      for (const name of Object.keys(variants)) byLayers[name] = sums[name] / count;
      Object.assign(state.layers, saved);
    }
    const whole = [];
    const every = Math.max(1, Math.ceil(allTimes.length / 100));
    for (let i = 0; i < allTimes.length; i += every) {
      state.version++;
      const start = performance.now();
      setTime(allTimes[i]);
      for (const panel of panels) panel.ctx.getImageData(0, 0, 1, 1);
      whole.push(performance.now() - start);
    }
    state.t = hash.t === null ? tMin : Math.min(tMax, Math.max(tMin, hash.t));
    state.version++;
    setTime(state.t);
    return {
      what: `ms per frame, the fastest of ${DRAW_REPEATS} tries: canvas commands plus a 1-pixel readback that forces rasterisation; play: each frame after the one before (trails extended), seek: each frame from scratch`,
      per_run: perRun,
      run0_mean_by_layers: byLayers,
      full_render: summary(whole),
    };
  }
})();
