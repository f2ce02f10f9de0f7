// editor-page.js: the standalone editor page (editor.html) around mountEditor.
import { mountEditor } from './editor.js';

const q = new URLSearchParams(location.search);
const nums = (s) => (s ? s.split(',').map(Number) : null);
const list = document.getElementById('op-list');
const count = document.getElementById('op-count');

function show(op) {
  count.textContent = String(op.seq);
  const what = op.type === 'step' ? `step ${op.from} → ${op.to}`
    : `${op.type}${op.axis !== undefined ? ` axis ${op.axis + 1}` : ''}${op.column !== undefined ? ` column ${op.column > 0 ? '+' : ''}${op.column}` : ''}`;
  list.prepend(Object.assign(document.createElement('li'), { textContent: `${(op.t / 1000).toFixed(1)} s: ${what}` }));
  while (list.children.length > 50) list.lastChild.remove();
}

try {
  const editor = await mountEditor(document.getElementById('editor'), {
    conditions: q.get('conditions') === 'sliders' ? 'sliders' : 'grid+sliders',
    target: nums(q.get('target')) ? { x: nums(q.get('target')) } : null,
    initial: nums(q.get('at')),
    onOperation: show,
  });
  window.triadEditor = editor; // for the browser test and the console
  document.getElementById('op-download').addEventListener('click', () => {
    const blob = new Blob([JSON.stringify({ space: editor.space.version, operations: editor.log }, null, 1) + '\n'], { type: 'application/json' });
    const a = Object.assign(document.createElement('a'), { href: URL.createObjectURL(blob), download: 'triad-editor-log.json' });
    document.body.append(a);
    a.click();
    a.remove();
  });
} catch (e) {
  console.error(e);
}
