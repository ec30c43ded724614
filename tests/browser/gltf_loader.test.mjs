// `tson export --to gltf` loads in three.js's GLTFLoader (npm three, served from loopback) in
// headless Chromium: one mesh with the fitted textures and KHR_materials_specular, no error.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { createServer } from 'node:http';
import { mkdtempSync, readFileSync, rmSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, normalize } from 'node:path';
import { fileURLToPath } from 'node:url';

import { launch, watchedPage } from './chromium.mjs';

const TSON = process.env.TSON_BIN;
const THREE = join(dirname(fileURLToPath(import.meta.url)), 'node_modules', 'three');

const PAGE = `<!doctype html><meta charset="utf-8">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js", "three/addons/": "/three/examples/jsm/"}}</script>
<script type="module">
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const gltf = await new GLTFLoader().loadAsync('/gltf/sample.gltf');
const meshes = [];
gltf.scene.traverse((o) => { if (o.isMesh) meshes.push(o); });
const m = meshes[0].material;
window.result = {
  meshes: meshes.length, type: m.type, metalness: m.metalness, roughness: m.roughness,
  map: m.map ? [m.map.image.width, m.map.image.height] : null, roughnessMap: !!m.roughnessMap,
  specularIntensity: m.specularIntensity, specularIntensityMap: !!m.specularIntensityMap,
  vertices: meshes[0].geometry.attributes.position.count,
};
</script>`;

function serve(gltfDir) {
  const types = { '.js': 'text/javascript', '.gltf': 'model/gltf+json', '.bin': 'application/octet-stream', '.png': 'image/png' };
  const server = createServer((req, res) => {
    const url = decodeURIComponent(new URL(req.url, 'http://localhost').pathname);
    let file = null;
    if (url === '/favicon.ico') {
      res.writeHead(204);
      return res.end();
    }
    if (url === '/') {
      res.writeHead(200, { 'content-type': 'text/html' });
      return res.end(PAGE);
    } else if (url.startsWith('/three/')) file = join(THREE, normalize(url.slice(7)));
    else if (url.startsWith('/gltf/')) file = join(gltfDir, normalize(url.slice(6)));
    if (!file || !existsSync(file)) {
      res.writeHead(404);
      return res.end();
    }
    const ext = file.slice(file.lastIndexOf('.'));
    res.writeHead(200, { 'content-type': types[ext] || 'application/octet-stream' });
    res.end(readFileSync(file));
  });
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => resolve(server)));
}

test('GLTFLoader loads the glTF export with its fitted material', async () => {
  assert.ok(TSON, 'TSON_BIN must name the tson binary');
  const dir = mkdtempSync(join(tmpdir(), 'tson-gltf-loader-'));
  const run = (...args) => execFileSync(TSON, args, { stdio: ['ignore', 'pipe', 'inherit'] });
  run('simulate', '--preset', 'mixed', '--size', '8', '--out', join(dir, 'set'));
  run('fit', join(dir, 'set'), '--out', join(dir, 'maps'), '--backend', 'cpu');
  run('export', join(dir, 'maps'), '--to', 'gltf', '--out', join(dir, 'gltf'));
  const server = await serve(join(dir, 'gltf'));
  const browser = await launch();
  try {
    const { page, errors } = await watchedPage(browser);
    await page.goto(`http://127.0.0.1:${server.address().port}/`);
    await page.waitForFunction(() => window.result, null, { timeout: 30000 });
    const r = await page.evaluate(() => window.result);
    assert.deepEqual(errors, []);
    assert.equal(r.meshes, 1);
    assert.equal(r.type, 'MeshPhysicalMaterial');
    assert.equal(r.metalness, 0);
    assert.equal(r.roughness, 1);
    assert.deepEqual(r.map, [8, 8]);
    assert.ok(r.roughnessMap && r.specularIntensityMap, JSON.stringify(r));
    assert.equal(r.specularIntensity, 1);
    assert.equal(r.vertices, 4);
  } finally {
    await browser.close();
    server.close();
    rmSync(dir, { recursive: true, force: true });
  }
});
