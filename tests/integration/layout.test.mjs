// layout.test.mjs: server/'s subsystem folders stay layered (server/README.md,
// Layout). The order is the Makefile's SERVER_DIRS, bottom to top: a file may
// include and call only its own folder, the folders below it and analysis/;
// analysis/ never uses server/; only server/store/ speaks SQL or includes
// store_internal.h; no two files call each other in a circle; and no comment
// points at the issue tracker. Calls are read from the built objects (nm).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { existsSync, readdirSync, readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const root = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
const makefile = readFileSync(join(root, 'Makefile'), 'utf8');
const order = makefile.match(/^SERVER_DIRS\s*:=\s*(.+)$/m)[1].trim().split(/\s+/);

// file name -> folder ('analysis' or a server folder); every source file.
const folderOf = new Map();
const sources = [];
for (const dir of ['analysis', ...order]) {
  const path = dir === 'analysis' ? 'analysis' : join('server', dir);
  for (const f of readdirSync(join(root, path)).sort()) {
    if (!/\.[ch]$/.test(f)) continue;
    assert.ok(!folderOf.has(f), `${f} exists in two folders`);
    folderOf.set(f, dir);
    sources.push({ dir, file: f, path: join(path, f) });
  }
}
const rank = (dir) => (dir === 'analysis' ? -1 : order.indexOf(dir));

test('includes go only downwards, and store internals stay in store/', () => {
  const bad = [];
  for (const s of sources) {
    const text = readFileSync(join(root, s.path), 'utf8');
    for (const [, inc] of text.matchAll(/#include "([^"]+)"/g)) {
      const to = folderOf.get(inc);
      if (to === undefined) continue; // generated or a test helper
      if (s.dir === 'analysis' ? to !== 'analysis' : rank(to) > rank(s.dir))
        bad.push(`${s.path} includes ${to}/${inc}`);
      if (inc === 'store_internal.h' && s.dir !== 'store') bad.push(`${s.path} includes ${inc}`);
    }
  }
  assert.deepEqual(bad, []);
});

test('only server/store/ calls SQLite', () => {
  const bad = sources
    .filter((s) => s.dir !== 'store')
    .filter((s) => /\bsqlite3_[a-z_0-9]+\s*\(/.test(readFileSync(join(root, s.path), 'utf8')))
    .map((s) => s.path);
  assert.deepEqual(bad, []);
});

test('no call runs up a layer, and no files call each other in a circle', () => {
  // The objects beside the binary under test (make sets TRIAD_BIN; BUILD may differ).
  const build = join(process.env.TRIAD_BIN ? dirname(process.env.TRIAD_BIN) : join(root, 'build'), 'obj');
  const defs = new Map(); // symbol -> source path
  const uses = new Map(); // source path -> undefined symbols
  for (const s of sources.filter((x) => x.file.endsWith('.c'))) {
    const obj = join(build, s.path.replace(/\.c$/, '.o'));
    assert.ok(existsSync(obj), `${obj} is built (make builds it before the tests)`);
    const out = execFileSync('nm', ['-g', obj], { encoding: 'utf8' });
    const u = [];
    for (const line of out.split('\n')) {
      const p = line.trim().split(/\s+/);
      if (p.length === 3 && 'TDBR'.includes(p[1])) defs.set(p[2], s);
      else if (p.length === 2 && p[0] === 'U') u.push(p[1]);
    }
    uses.set(s, u);
  }
  const edges = new Map();
  const bad = [];
  for (const [s, u] of uses) {
    const to = new Set();
    for (const sym of u) {
      const d = defs.get(sym);
      if (!d || d === s) continue;
      to.add(d);
      if (s.dir === 'analysis' ? d.dir !== 'analysis' : rank(d.dir) > rank(s.dir))
        bad.push(`${s.path} calls ${sym} of ${d.path}`);
    }
    edges.set(s, to);
  }
  assert.deepEqual(bad, []);
  // Tarjan's strongly connected components: any with two files is a circle.
  let next = 0;
  const index = new Map(), low = new Map(), stack = [], on = new Set(), circles = [];
  const visit = (v) => {
    index.set(v, next); low.set(v, next); next++; stack.push(v); on.add(v);
    for (const w of edges.get(v) ?? []) {
      if (!index.has(w)) { visit(w); low.set(v, Math.min(low.get(v), low.get(w))); }
      else if (on.has(w)) low.set(v, Math.min(low.get(v), index.get(w)));
    }
    if (low.get(v) === index.get(v)) {
      const comp = [];
      let w;
      do { w = stack.pop(); on.delete(w); comp.push(w.path); } while (w !== v);
      if (comp.length > 1) circles.push(comp.sort());
    }
  };
  for (const v of edges.keys()) if (!index.has(v)) visit(v);
  assert.deepEqual(circles, []);
});

test('no source comment cites the issue tracker', () => {
  const bad = sources
    .filter((s) => /\bissues? #?\d+/i.test(readFileSync(join(root, s.path), 'utf8')))
    .map((s) => s.path);
  assert.deepEqual(bad, []);
});
