// editor.js: the perceptual editor of the paper's §7.1 (Fig. 7), as an ES module.
//
//   import { mountEditor } from './editor.js';
//   const editor = await mountEditor(element, {
//     api: '/api/v1/space',         // where GET /api/v1/space and /image live
//     conditions: 'grid+sliders',   // or 'sliders' (the paper's interface 3: no grid)
//     target: null,                 // optional target: an image URL, or {x: [...]} a point
//     initial: null,                // the first point (default: the box's centre)
//     steps: [1/16, 1/8, 1/4],      // step sizes offered, as fractions of each axis's range
//     step: 1,                      // index into steps of the first step size
//     gridSize: 128, viewSize: 256, // requested image sizes (longer side, pixels)
//     exportControls: true,         // show "Export coordinates" (and BRDF when available)
//     spaceInfo: true,              // show x = (...) and the space's line (axes, variance, source)
//     onOperation(op) {},           // called for every grid click, slider move, undo, redo, step change
//   });
//   editor.getPoint(); editor.undo(); editor.redo();
//   editor.setPoint(x);  // a new start set by the page: not an operation, clears undo and redo
//   editor.flush();      // ends a slider operation under way (getPoint and log do it too)
//   editor.log;          // every operation so far (the same objects onOperation got)
//   editor.space;        // the GET /api/v1/space body
//   editor.destroy();
//
// An operation is {seq, type: 'grid'|'slider'|'undo'|'redo'|'step', axis?, column?, from, to,
// t (ms since mount, performance.now), time (ISO 8601 wall clock)}; for grid, slider, undo and
// redo, from/to are points (arrays of d numbers), for step the step fractions.
// Record = screen: every change of the point the page shows is one operation, whatever made it
// (a grid click or key, a click on a slider's track, a drag, a slider's arrow key), so replaying
// the log's "to" points from the start ends at the point on screen, and undo returns to it.
// Grid cells beyond the box (the stimuli's extent per axis) show no image but the reason.
// The grid (§7.1): one row per axis, 5 images at uniform steps in increasing order with the
// current point in the centre column; clicking an image makes it the current point and
// re-centres every row. Sliders and grid follow each other. Keyboard: Tab into the grid, the
// arrow keys move within it, Enter or Space picks; ctrl+Z / ctrl+shift+Z (or ctrl+Y) undo and
// redo; sliders take the arrow keys as usual.

const COLUMNS = 5;
const HALF = 2;

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? '' : String(v));
  }
  for (const c of children) if (c) e.append(c);
  return e;
}

// Six significant digits: short URLs, and the same point always gives the same URL (cache).
const round = (v) => Number(Number(v).toPrecision(6));
const roundPoint = (x) => x.map(round);
const same = (a, b) => a.length === b.length && a.every((v, i) => v === b[i]);
const fmt = (v) => (Math.abs(v) < 1e-9 ? '0' : v.toPrecision(3));

export async function mountEditor(root, options = {}) {
  const o = {
    api: '/api/v1/space',
    conditions: 'grid+sliders',
    target: null,
    initial: null,
    steps: [1 / 16, 1 / 8, 1 / 4],
    step: 1,
    gridSize: 128,
    viewSize: 256,
    exportControls: true,
    spaceInfo: true,
    onOperation: null,
    ...options,
  };
  const res = await fetch(o.api, { headers: { Accept: 'application/json' } });
  const space = await res.json().catch(() => null);
  if (!res.ok || !space) {
    const msg = space?.error?.message || `GET ${o.api}: HTTP ${res.status}`;
    root.replaceChildren(el('p', { class: 'ed-error', role: 'alert', text: `No perceptual space: ${msg}` }));
    throw new Error(msg);
  }
  const d = space.dimensions;
  const lo = space.axes.map((a) => a.min);
  const hi = space.axes.map((a) => a.max);
  const range = lo.map((l, a) => hi[a] - l);
  const clampAxis = (a, v) => Math.min(hi[a], Math.max(lo[a], v));
  const clamp = (x) => roundPoint(x.map((v, a) => clampAxis(a, v)));
  const withGrid = o.conditions !== 'sliders';
  const t0 = performance.now();

  // The first point as given (not rounded): it is the start the server knows, and a trial
  // finished without an operation must end exactly there.
  let point = (Array.isArray(o.initial) && o.initial.length === d ? o.initial : space.centre).map((v, a) => clampAxis(a, Number(v)));
  let stepIndex = Math.min(Math.max(0, o.step | 0), o.steps.length - 1);
  const past = [];   // undo stack of points
  const future = []; // redo stack
  const log = [];
  let destroyed = false;
  // The slider operation under way: from its first input event until it is committed (its
  // change event, the slider losing focus, or any other operation or read of the point), so
  // that a drag is one operation and a click on the track or an arrow key is one too.
  let sliding = null; // {axis, from}

  const imageURL = (x, size) =>
    `${o.api}/image?x=${x.map(String).join(',')}&size=${size}&v=${encodeURIComponent(space.version)}`;

  function record(op) {
    const full = { seq: log.length + 1, ...op, t: Math.round((performance.now() - t0) * 10) / 10, time: new Date().toISOString() };
    log.push(full);
    if (typeof o.onOperation === 'function') {
      try { o.onOperation(full); } catch (e) { console.error('onOperation:', e); }
    }
    return full;
  }

  // ---------- the DOM ----------
  root.classList.add('ed-root');
  root.replaceChildren();
  const status = el('p', { class: 'visually-hidden', 'aria-live': 'polite' });

  const gridSection = el('section', { class: 'ed-grid-section', 'aria-label': 'Image navigation' });
  const gridHead = el('div', { class: 'ed-section-head' }, el('h2', { text: 'Image navigation' }));
  const stepSelect = el('select', { class: 'ed-step', 'aria-label': 'Step size of the grid' });
  o.steps.forEach((s, i) => stepSelect.append(el('option', { value: String(i), text: `${Math.round(s * 1000) / 10}% of the axis` })));
  stepSelect.value = String(stepIndex);
  stepSelect.addEventListener('change', () => {
    const from = o.steps[stepIndex];
    stepIndex = Number(stepSelect.value);
    record({ type: 'step', from, to: o.steps[stepIndex] });
    renderGrid();
  });
  gridHead.append(el('label', { class: 'ed-step-label' }, 'Step ', stepSelect));
  const grid = el('div', { class: 'ed-grid', role: 'grid', 'aria-label': `Navigation grid: ${d} axes, ${COLUMNS} steps each` });
  root.style.setProperty('--ed-rows-n', String(d));
  gridSection.append(gridHead, grid);

  const cells = []; // cells[a][k] = {button, img, x}
  for (let a = 0; a < d; a++) {
    const row = el('div', { class: 'ed-row', role: 'row', 'aria-label': `Axis ${a + 1}` });
    row.append(el('span', { class: 'ed-axis', role: 'rowheader', text: `${a + 1}` }));
    cells[a] = [];
    for (let k = 0; k < COLUMNS; k++) {
      const img = el('img', { alt: '', width: o.gridSize, height: o.gridSize, draggable: 'false', decoding: 'async' });
      const note = el('span', { class: 'ed-outside-note', text: 'beyond the space', hidden: true });
      const button = el('button', { type: 'button', class: 'ed-cell' + (k === HALF ? ' ed-current' : ''), role: 'gridcell', tabindex: '-1', 'data-axis': a, 'data-col': k - HALF }, img, note);
      button.addEventListener('click', () => pickCell(a, k));
      row.append(button);
      cells[a].push({ button, img, note, x: null });
    }
    grid.append(row);
  }
  let focusA = 0, focusK = HALF;
  cells[0][HALF].button.tabIndex = 0;
  grid.addEventListener('keydown', (ev) => {
    const moves = { ArrowLeft: [0, -1], ArrowRight: [0, 1], ArrowUp: [-1, 0], ArrowDown: [1, 0], Home: [0, -COLUMNS], End: [0, COLUMNS] };
    const m = moves[ev.key];
    if (!m) return;
    ev.preventDefault();
    focusCell(Math.min(d - 1, Math.max(0, focusA + m[0])), Math.min(COLUMNS - 1, Math.max(0, focusK + m[1])));
  });
  function focusCell(a, k) {
    cells[focusA][focusK].button.tabIndex = -1;
    focusA = a; focusK = k;
    cells[a][k].button.tabIndex = 0;
    cells[a][k].button.focus();
  }

  const sliderSection = el('section', { class: 'ed-slider-section', 'aria-label': 'Sliders' }, el('div', { class: 'ed-section-head' }, el('h2', { text: 'Sliders' })));
  const sliders = [];
  for (let a = 0; a < d; a++) {
    const id = `ed-slider-${Math.random().toString(36).slice(2)}-${a}`;
    const input = el('input', { type: 'range', id, class: 'ed-slider', min: lo[a], max: hi[a], step: range[a] / 1000 || 'any', 'data-axis': a });
    const value = el('output', { class: 'ed-value', for: id });
    input.addEventListener('input', () => {
      if (sliding && sliding.axis !== a) commitSlide();
      if (!sliding) sliding = { axis: a, from: point.slice() };
      const x = point.slice();
      x[a] = round(clampAxis(a, Number(input.value)));
      point = x;
      value.textContent = fmt(x[a]);
      scheduleRender();
    });
    // Chromium's order for a click on the track is pointerdown, input, focus, pointerup, change
    // (and the blur of the slider focused before comes after this one's first input); for an
    // arrow key keydown, input, change. This slider's change, or its losing the focus, ends
    // its operation.
    const end = () => { if (sliding && sliding.axis === a) commitSlide(); };
    input.addEventListener('change', end);
    input.addEventListener('blur', end);
    sliders.push({ input, value });
    sliderSection.append(el('div', { class: 'ed-slider-row' }, el('label', { for: id, class: 'ed-axis', text: `Axis ${a + 1}` }), input, value));
  }

  const utils = el('section', { class: 'ed-utils', 'aria-label': 'Current material' });
  const viewImg = el('img', { class: 'ed-view', alt: 'The current material', width: o.viewSize, height: o.viewSize });
  const views = el('div', { class: 'ed-views' }, el('figure', {}, viewImg, el('figcaption', { text: 'Current' })));
  let targetURL = null;
  if (o.target) {
    targetURL = typeof o.target === 'string' ? o.target : Array.isArray(o.target.x) ? imageURL(roundPoint(o.target.x), o.viewSize) : null;
    if (targetURL) {
      root.classList.add('ed-has-target');
      views.prepend(el('figure', { class: 'ed-target' }, el('img', { class: 'ed-target-img', src: targetURL, alt: 'The target material', width: o.viewSize, height: o.viewSize }), el('figcaption', { text: 'Target' })));
    }
  }
  const undoBtn = el('button', { type: 'button', class: 'ed-undo', 'aria-keyshortcuts': 'Control+Z', title: 'Undo (ctrl+Z)', text: 'Undo' });
  const redoBtn = el('button', { type: 'button', class: 'ed-redo', 'aria-keyshortcuts': 'Control+Shift+Z Control+Y', title: 'Redo (ctrl+shift+Z)', text: 'Redo' });
  undoBtn.addEventListener('click', () => undo());
  redoBtn.addEventListener('click', () => redo());
  const coords = el('output', { class: 'ed-coords', 'aria-label': 'Current coordinates' });
  utils.append(views, el('div', { class: 'ed-history' }, undoBtn, redoBtn));
  if (o.spaceInfo) utils.append(el('p', { class: 'ed-coords-line' }, 'x = ', coords));
  if (o.exportControls) {
    const exp = el('div', { class: 'ed-export' });
    const coordsBtn = el('button', { type: 'button', class: 'ed-export-coords', text: 'Export coordinates' });
    coordsBtn.addEventListener('click', () => {
      const body = JSON.stringify({ x: point, version: space.version, source: space.source, stimuli: space.n }, null, 1);
      download(new Blob([body + '\n'], { type: 'application/json' }), 'triad-point.json');
    });
    exp.append(coordsBtn);
    if (space.brdf) {
      const brdfLink = el('a', { class: 'ed-export-brdf button', href: '#', download: 'triad-space.binary', text: 'Export BRDF (.binary)' });
      brdfLink.addEventListener('click', () => { brdfLink.href = `${o.api}/brdf?x=${point.join(',')}&v=${encodeURIComponent(space.version)}`; });
      exp.append(brdfLink);
    }
    utils.append(exp);
  }
  if (o.spaceInfo) {
    const meta = el('p', { class: 'ed-meta' });
    const kept = space.variance_kept == null ? '' : `, ${(100 * space.variance_kept).toFixed(1)}% of the variance`;
    meta.textContent = `${d} axes${kept} · ${space.n} materials · ${space.source?.kind === 'final' ? `final embedding of batch ${space.source.batch}` : 'embedding file'}`;
    utils.append(meta);
  }

  const layout = el('div', { class: 'ed-layout' + (withGrid ? '' : ' ed-no-grid') });
  if (withGrid) layout.append(gridSection);
  layout.append(sliderSection, utils);
  root.append(layout, status);

  function download(blob, name) {
    const url = URL.createObjectURL(blob);
    const a = el('a', { href: url, download: name });
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  }

  root.addEventListener('keydown', (ev) => {
    if (!(ev.ctrlKey || ev.metaKey) || ev.altKey) return;
    const k = ev.key.toLowerCase();
    if (k === 'z' && !ev.shiftKey) { ev.preventDefault(); undo(); }
    else if ((k === 'z' && ev.shiftKey) || k === 'y') { ev.preventDefault(); redo(); }
  });

  // ---------- state changes ----------
  // Every change of the point the screen shows becomes one operation: a slider's change is
  // recorded here at the latest, before anything else can change or read the point.
  function commitSlide() {
    const s = sliding;
    sliding = null;
    if (!s || same(s.from, point)) return;
    past.push(s.from);
    future.length = 0;
    record({ type: 'slider', axis: s.axis, from: s.from, to: point.slice() });
    render();
  }
  function pickCell(a, k) {
    commitSlide();
    const c = cells[a][k];
    if (!c.x || c.button.disabled) return;
    const from = point.slice();
    if (!same(c.x, point)) {
      past.push(from);
      future.length = 0;
      point = c.x.slice();
    }
    record({ type: 'grid', axis: a, column: k - HALF, from, to: point.slice() });
    render();
    focusCell(a, HALF); // the picked image is now the centre of its row
  }
  function undo() {
    commitSlide();
    if (!past.length) return false;
    const from = point.slice();
    future.push(from);
    point = past.pop();
    record({ type: 'undo', from, to: point.slice() });
    render();
    return true;
  }
  function redo() {
    commitSlide();
    if (!future.length) return false;
    const from = point.slice();
    past.push(from);
    point = future.pop();
    record({ type: 'redo', from, to: point.slice() });
    render();
    return true;
  }

  // ---------- rendering ----------
  // While a slider is dragged the large view follows every frame, the grid (15-20 images)
  // at most every GRID_MS, with a trailing update, so a drag does not flood the server.
  const GRID_MS = 120;
  let frame = 0, gridTimer = 0, lastGrid = 0;
  function scheduleRender() {
    if (frame) return;
    frame = requestAnimationFrame(() => {
      frame = 0;
      const wait = lastGrid + GRID_MS - performance.now();
      if (wait <= 0) { render(); return; }
      render(false);
      if (!gridTimer) gridTimer = setTimeout(() => { gridTimer = 0; render(); }, wait);
    });
  }
  function renderGrid() {
    if (!withGrid) return;
    const step = o.steps[stepIndex];
    for (let a = 0; a < d; a++) {
      for (let k = 0; k < COLUMNS; k++) {
        const c = cells[a][k];
        const v = round(point[a] + (k - HALF) * step * range[a]);
        const slack = 1e-6 * range[a]; // what rounding to six digits may add
        const inside = k === HALF || (v >= lo[a] - slack && v <= hi[a] + slack);
        const x = point.slice();
        if (k !== HALF) x[a] = round(clampAxis(a, v)); // the centre is the current point itself
        c.x = inside ? x : null;
        c.button.disabled = !inside;
        c.button.classList.toggle('ed-outside', !inside);
        const label = inside ? `Axis ${a + 1} = ${fmt(x[a])}${k === HALF ? ' (current)' : ''}`
          : `Axis ${a + 1} = ${fmt(v)}: beyond the space (its materials span ${fmt(lo[a])} to ${fmt(hi[a])})`;
        c.button.setAttribute('aria-label', label);
        c.button.title = inside ? '' : label;
        // A cell beyond the box has no image: grey, with the reason, never a broken image.
        c.img.hidden = !inside;
        c.note.hidden = inside;
        if (!inside) c.img.removeAttribute('src');
        else if (c.img.getAttribute('src') !== imageURL(x, o.gridSize)) c.img.src = imageURL(x, o.gridSize);
      }
    }
  }
  function render(andGrid = true) {
    if (destroyed) return;
    for (let a = 0; a < d; a++) {
      if (Number(sliders[a].input.value) !== point[a]) sliders[a].input.value = String(point[a]);
      sliders[a].value.textContent = fmt(point[a]);
    }
    const src = imageURL(point, o.viewSize);
    if (viewImg.getAttribute('src') !== src) viewImg.src = src;
    coords.textContent = `(${point.map(fmt).join(', ')})`;
    undoBtn.disabled = past.length === 0;
    redoBtn.disabled = future.length === 0;
    if (!andGrid) return;
    lastGrid = performance.now();
    renderGrid();
  }
  render();

  return {
    space,
    get log() { commitSlide(); return log; },
    root,
    getPoint: () => { commitSlide(); return point.slice(); },
    flush: commitSlide,
    setPoint(x) {
      commitSlide();
      if (!Array.isArray(x) || x.length !== d || !x.every(Number.isFinite)) throw new Error(`setPoint: ${d} finite numbers`);
      point = clamp(x);
      past.length = 0;
      future.length = 0;
      render();
    },
    getStep: () => o.steps[stepIndex],
    undo,
    redo,
    destroy() {
      destroyed = true;
      if (frame) cancelAnimationFrame(frame);
      if (gridTimer) clearTimeout(gridTimer);
      root.replaceChildren();
      root.classList.remove('ed-root', 'ed-has-target');
    },
  };
}
