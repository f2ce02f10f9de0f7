// png.mjs: writes RGB PNG files for tests (zlib + CRC-32, no dependency), so
// a test can make a researcher's "own images" of any size and colour.
import { deflateSync } from 'node:zlib';
import { writeFileSync } from 'node:fs';

const CRC = new Uint32Array(256).map((_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});

function crc32(buf) {
  let c = 0xffffffff;
  for (const b of buf) c = CRC[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

function chunk(type, data) {
  const out = Buffer.alloc(12 + data.length);
  out.writeUInt32BE(data.length, 0);
  out.write(type, 4, 'latin1');
  data.copy(out, 8);
  out.writeUInt32BE(crc32(out.subarray(4, 8 + data.length)), 8 + data.length);
  return out;
}

// An 8-bit RGB PNG of w x h; pixel(x, y) returns [r, g, b] in 0-255.
export function pngBuffer(w, h, pixel) {
  const raw = Buffer.alloc(h * (1 + 3 * w));
  for (let y = 0; y < h; y++) {
    raw[y * (1 + 3 * w)] = 0; // filter: none
    for (let x = 0; x < w; x++) {
      const [r, g, b] = pixel(x, y);
      raw.set([r, g, b], y * (1 + 3 * w) + 1 + 3 * x);
    }
  }
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(w, 0);
  ihdr.writeUInt32BE(h, 4);
  ihdr.set([8, 2, 0, 0, 0], 8); // 8 bit, RGB
  return Buffer.concat([Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]), chunk('IHDR', ihdr),
    chunk('IDAT', deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]);
}

// Stimulus i of n: a colour disc of its own hue and size on grey, so the
// images differ in colour and in shape.
export function writeStimulus(file, i, n, size = 64) {
  const hue = (i / n) * 6, c = [0, 0, 0];
  const f = hue - Math.floor(hue), k = Math.floor(hue) % 6;
  const rgb = [[1, f, 0], [1 - f, 1, 0], [0, 1, f], [0, 1 - f, 1], [f, 0, 1], [1, 0, 1 - f]][k];
  for (let j = 0; j < 3; j++) c[j] = Math.round(40 + 200 * rgb[j]);
  const r = size * (0.2 + 0.25 * (i / n));
  writeFileSync(file, pngBuffer(size, size, (x, y) => {
    const d = Math.hypot(x - size / 2, y - size / 2);
    return d < r ? c : [128, 128, 128];
  }));
}
