// The server's routes (viewer/src/lib.rs), fetched past the browser's cache: the server re-reads
// the maps when they are refitted. Every name is relative to the page, so a server reached through
// a token in its path (`/TOKEN/`, a bind that is not loopback) gets the token on every fetch.

async function fetchOk(url) {
  const r = await fetch(url, { cache: 'no-store' });
  if (!r.ok) throw new Error(`${url}: ${r.status}`);
  return r;
}

const json = async (url) => (await fetchOk(url)).json();
const text = async (url) => (await fetchOk(url)).text();
const floats = async (url) => new Float32Array(await (await fetchOk(url)).arrayBuffer());

// Size, millimetres, layers with their ranges, captures, colour map, distances and the maps' version.
export const fetchInfo = () => json('api/info');
// relight.wgsl's per-texel weights.
export const fetchTexels = () => floats('api/texels');
export const fetchLayer = (name) => floats(`api/layer/${encodeURIComponent(name)}`);
// One texel's fitted values and every capture's luminance there.
export const fetchTexel = (x, y) => json(`api/texel/${x}/${y}`);
// A file of the engine's shaders/, by its name without `.wgsl`.
export const fetchShader = (name) => text(`shaders/${name}.wgsl`);
export const fetchPageShader = () => text('viewer.wgsl');

// Capture j as [R, G, B, valid] per texel, fetched once each: the server reads the captures once,
// when it starts.
const captures = new Map();
export async function fetchCapture(index) {
  if (!captures.has(index)) captures.set(index, await floats(`api/capture/${index}`));
  return captures.get(index);
}
