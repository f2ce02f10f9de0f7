// bot_helpers.mjs: what the scripted bots (memory_bot, image_bot) share. They
// play only the participant API, never the admin side that helpers.mjs's api()
// consults for a trial's truth.

// A small seeded PRNG (mulberry32), so a run is reproducible.
export function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

// The three pairs of a triplet's image positions.
export const PAIRS = [[0, 1], [0, 2], [1, 2]];

// One participant API call: {status, json}.
export async function json(base, method, path, body) {
  const res = await fetch(base + path, {
    method, headers: body ? { 'Content-Type': 'application/json' } : {}, body: body ? JSON.stringify(body) : undefined,
  });
  return { status: res.status, json: await res.json() };
}
