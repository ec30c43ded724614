// `tson view` in headless Chromium on WebGPU: the page loads with no error, its canvas matches
// `tson render`, dragging the light moves a glossy sample's highlight toward the new mirror
// point, layers and texel picking work, the maps refresh when refitted, the server refuses what it
// must, bound to every interface the page works through its token URL, and a browser without
// WebGPU is told so.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync, spawn } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, copyFileSync, renameSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import http from 'node:http';
import { chromium } from 'playwright-core';

import { launch, watchedPage, CHROMIUM, FLAGS } from './chromium.mjs';

const TSON = process.env.TSON_BIN;
let dir, server, url, browser;

before(async () => {
  assert.ok(TSON, 'TSON_BIN must name the tson binary');
  dir = mkdtempSync(join(tmpdir(), 'tson-viewer-'));
  const run = (...args) => execFileSync(TSON, args, { stdio: ['ignore', 'pipe', 'inherit'] });
  run('simulate', '--preset', 'smooth-tile', '--size', '48', '--noise', '0', '--out', join(dir, 'set'));
  run('fit', join(dir, 'set'), '--out', join(dir, 'maps'), '--backend', 'cpu');
  run('simulate', '--preset', 'brick', '--size', '48', '--noise', '0', '--out', join(dir, 'brick'));
  run('fit', join(dir, 'brick'), '--out', join(dir, 'brick-maps'), '--backend', 'cpu');
  server = spawn(TSON, ['view', join(dir, 'maps'), '--port', '0'], { stdio: ['ignore', 'pipe', 'inherit'] });
  url = await new Promise((resolve, reject) => {
    server.stdout.on('data', (d) => { const m = /http:\/\/[^ ]+\//.exec(d.toString()); if (m) resolve(m[0]); });
    server.on('exit', (code) => reject(new Error(`tson view exited with ${code}`)));
  });
  browser = await launch();
});

after(async () => {
  await browser?.close();
  server?.kill();
  rmSync(dir, { recursive: true, force: true });
});

async function openViewer() {
  const { page, errors } = await watchedPage(browser);
  await page.goto(url, { waitUntil: 'load' });
  await page.evaluate(() => window.tson.ready);
  return { page, errors };
}

// Mean |Δ| over RGB (in 1/255) between the page's pixels and a PNG, and the pixel count.
async function meanDifference(page, file) {
  return page.evaluate(async (png) => {
    const px = await window.tson.readPixels();
    const img = new Image();
    img.src = `data:image/png;base64,${png}`;
    await img.decode();
    const c = document.createElement('canvas');
    [c.width, c.height] = [img.width, img.height];
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const want = g.getImageData(0, 0, c.width, c.height).data;
    let sum = 0;
    for (let i = 0; i < want.length; i++) if (i % 4 !== 3) sum += Math.abs(want[i] - px[i]);
    return { mean: sum / (want.length * 0.75), n: want.length / 4 };
  }, readFileSync(file).toString('base64'));
}

// Texels whose colour differs between the two ways the page draws (shaded per pixel at one pixel
// per texel; shaded per texel by the compute pass and drawn over 2 × 2 pixels): none may.
async function pathsDiffer(page) {
  return page.evaluate(async () => {
    const [one, two] = [await window.tson.readPixels(1), await window.tson.readPixels(2)];
    const { width, height } = window.tson.state.info;
    let differ = 0;
    for (let y = 0; y < 2 * height; y++) {
      for (let x = 0; x < 2 * width; x++) {
        const [a, b] = [4 * ((y >> 1) * width + (x >> 1)), 4 * (y * 2 * width + x)];
        if ([0, 1, 2].some((c) => one[a + c] !== two[b + c])) differ++;
      }
    }
    return differ;
  });
}

// The brightness-weighted centroid of the brightest 5 % of pixels, in texels.
function highlight(px, width) {
  const lum = [];
  for (let i = 0; i < px.length / 4; i++) lum.push(px[4 * i] + px[4 * i + 1] + px[4 * i + 2]);
  const cut = [...lum].sort((a, b) => b - a)[Math.floor(lum.length * 0.05)];
  let sx = 0, sy = 0, s = 0;
  lum.forEach((v, i) => { if (v >= cut) { sx += v * (i % width); sy += v * Math.floor(i / width); s += v; } });
  return [sx / s, sy / s];
}

test('the page loads and its canvas matches tson render', async () => {
  const { page, errors } = await openViewer();
  const ref = join(dir, 'render.png');
  // The page opens with the capture set's geometry (distant here).
  const state = await page.evaluate(() => ({ ...window.tson.state, info: undefined }));
  assert.deepEqual([state.light, state.view, state.exposure, state.lightDistance, state.cameraDistance], [{ theta: 37.4, phi: 180 }, { theta: 37.4, phi: 0 }, 2, 0, 0]);
  // Compared with a near lamp (each texel its own directions) and with distant ones.
  for (const [distance, name] of [['150', 'near'], [null, 'distant']]) {
    const args = ['render', join(dir, 'maps'), '--light', '37.4,180', '--view', '37.4,0', '--exposure', '2', '--out', `${ref}.${name}.png`];
    if (distance) args.push('--light-distance', distance);
    execFileSync(TSON, args);
  }
  await page.evaluate(() => { window.tson.state.lightDistance = 150; });
  const diff = await meanDifference(page, `${ref}.near.png`);
  assert.equal(diff.n, 48 * 48);
  assert.ok(diff.mean <= 2, `near lamp: mean |Δ| = ${diff.mean}/255`);
  assert.equal(await pathsDiffer(page), 0, 'near lamp: per-pixel and per-texel shading differ');
  await page.evaluate(() => { window.tson.state.lightDistance = 0; });
  const far = (await meanDifference(page, `${ref}.distant.png`)).mean;
  assert.ok(far <= 2, `distant lamp: mean |Δ| = ${far}/255`);
  assert.equal(await pathsDiffer(page), 0, 'distant lamp: per-pixel and per-texel shading differ');
  assert.deepEqual(errors, []);
  await page.close();
});

test('dragging the light moves the highlight toward the new mirror point', async () => {
  const { page, errors } = await openViewer();
  // Camera distant at (20°, 0°), lamp 150 mm away at (20°, 180°): the highlight is at the centre.
  await page.evaluate(() => { Object.assign(window.tson.state, { view: { theta: 20, phi: 0 }, light: { theta: 20, phi: 180 }, exposure: 1, lightDistance: 150 }); window.tson.render(); });
  const before = highlight(await page.evaluate(async () => Array.from(await window.tson.readPixels())), 48);
  // Drag the light's marker to (20°, 90°) on the disk.
  const box = await page.locator('#light-disk').boundingBox();
  const at = async (theta, phi) => {
    const [x, y, rim] = await page.evaluate(([t, p]) => [...window.tson.project(t, p), window.tson.diskRim], [theta, phi]);
    return [box.x + box.width / 2 * (1 + rim * x), box.y + box.height / 2 * (1 - rim * y)];
  };
  const [x0, y0] = await at(20, 180);
  const [x1, y1] = await at(20, 90);
  await page.mouse.move(x0, y0);
  await page.mouse.down();
  await page.mouse.move(x1, y1, { steps: 8 });
  await page.mouse.up();
  const light = await page.evaluate(() => window.tson.state.light);
  assert.ok(Math.abs(light.theta - 20) < 1.5 && Math.abs(light.phi - 90) < 4, JSON.stringify(light));
  const after = highlight(await page.evaluate(async () => Array.from(await window.tson.readPixels())), 48);
  // Where the mirror condition now holds (h = n), by geometry: the sample point P with
  // normalize(D·l − P) the mirror image of v; in texels (image right +x, image down −y).
  const rad = Math.PI / 180, d = 150;
  const l = [Math.sin(20 * rad) * Math.cos(light.phi * rad), Math.sin(20 * rad) * Math.sin(light.phi * rad), Math.cos(20 * rad)].map((c) => c * d);
  const mirror = [-Math.sin(20 * rad), 0, Math.cos(20 * rad)];
  const t = l[2] / mirror[2];
  const P = [l[0] - t * mirror[0], l[1] - t * mirror[1]];
  const target = [(P[0] / 50 + 0.5) * 48 - 0.5, (0.5 - P[1] / 50) * 48 - 0.5];
  const moved = [after[0] - before[0], after[1] - before[1]];
  const toward = [target[0] - before[0], target[1] - before[1]];
  const along = (moved[0] * toward[0] + moved[1] * toward[1]) / Math.hypot(...toward);
  assert.ok(along >= 2, `the highlight moved ${moved.map((v) => v.toFixed(1))} texels; toward ${toward.map((v) => v.toFixed(1))}: ${along.toFixed(2)}`);
  assert.deepEqual(errors, []);
  await page.close();
});

test('layers, captures and texel picking', async () => {
  const { page, errors } = await openViewer();
  await page.selectOption('#mode', 'layer:sigma');
  await page.waitForFunction(() => window.tson.state.layer === 'sigma');
  assert.match(await page.textContent('#legend'), /^sigma: σ, the facet slope standard deviation \(rad\)/);
  const px = await page.evaluate(async () => Array.from(await window.tson.readPixels()));
  const colormap = await page.evaluate(() => window.tson.state.info.colormap.map((c) => c.map((v) => Math.round(v * 255))));
  // Every pixel is a colour of the map; grout (σ 0.42, texel 0) is further along it than glaze.
  const index = (i) => colormap.findIndex((c) => Math.abs(c[0] - px[4 * i]) <= 1 && Math.abs(c[1] - px[4 * i + 1]) <= 1 && Math.abs(c[2] - px[4 * i + 2]) <= 1);
  assert.ok(index(0) >= 0 && index(10 * 48 + 10) >= 0, 'colours from the colour map');
  assert.ok(index(0) > index(10 * 48 + 10), `grout ${index(0)} vs glaze ${index(10 * 48 + 10)}`);
  assert.equal(await pathsDiffer(page), 0, 'layer: per-pixel and per-texel shading differ');
  await page.selectOption('#mode', 'capture');
  // The status changes when the capture is drawn (state.capture is set before it is fetched).
  await page.waitForFunction(() => /^capture, capture \d+ \(\d+\.png\)/.test(document.getElementById('status').textContent));
  assert.ok(await page.evaluate(() => window.tson.state.capture >= 0));
  assert.equal(await pathsDiffer(page), 0, 'capture: per-pixel and per-texel shading differ');
  await page.selectOption('#mode', 'residual');
  await page.waitForFunction(() => document.getElementById('status').textContent.startsWith('residual, capture '));
  assert.equal(await pathsDiffer(page), 0, 'residual: per-pixel and per-texel shading differ');
  // Picking a texel by clicking the canvas.
  const box = await page.locator('#sample').boundingBox();
  await page.mouse.click(box.x + box.width * (20.5 / 48), box.y + box.height * (30.5 / 48));
  await page.waitForFunction(() => window.tson.state.picked !== null);
  const picked = await page.evaluate(() => ({ x: window.tson.state.picked.x, y: window.tson.state.picked.y, n: window.tson.state.picked.captures.length }));
  assert.deepEqual(picked, { x: 20, y: 30, n: 69 });
  await page.waitForFunction(() => document.getElementById('texel-readout').textContent.startsWith('texel (20, 30)'));
  const plot = await page.evaluate(() => window.tson.pickTexel(20, 30));
  assert.equal(plot.curve.length, 179);
  assert.ok(plot.data.length >= 3, `${plot.data.length} in-plane points`);
  // The model at the measured in-plane points is close to the data (a noise-free fit).
  for (const d of plot.data) {
    const m = plot.curve.find((c) => c[0] === Math.round(d.s));
    if (m && Math.abs(d.s - Math.round(d.s)) < 1e-6) assert.ok(Math.abs(m[1] - d.v) <= 0.05 * d.v + 1e-3, `θr ${d.s}: model ${m[1]} vs data ${d.v}`);
  }
  assert.deepEqual(errors, []);
  await page.close();
});

// The residual's value at each pixel from viewer.wgsl's colours (red: model brighter, blue:
// darker, full colour at ±scale), null where the pixel is not a residual colour (masked: grey).
function residuals(px, scale) {
  const out = [];
  for (let i = 0; i < px.length / 4; i++) {
    const [r, g, b] = [px[4 * i], px[4 * i + 1], px[4 * i + 2]];
    if (r === 255 && g === b) out.push(((255 - g) / 255) * scale);
    else if (b === 255 && r === g) out.push(((r - 255) / 255) * scale);
    else out.push(null);
  }
  return out;
}

test('the residual at every capture is taken at its own light and view, below the noise', async () => {
  const { page, errors } = await openViewer();
  await page.selectOption('#mode', 'residual');
  await page.waitForFunction(() => document.getElementById('status').textContent.includes('at its own light and view'));
  const n = await page.evaluate(() => window.tson.state.info.captures.length);
  assert.equal(n, 69);
  // At a high exposure the scale is fine: full colour at ±0.1 / exposure.
  await page.evaluate(() => { window.tson.state.exposure = 8; });
  const scale = 0.1 / 8;
  // The simulated set's default noise at full scale (simulate --noise 0.01): a noise-free fit must
  // stay well below it at every capture's own geometry.
  const noise = 0.01;
  for (let i = 0; i < n; i++) {
    const { px, light, view, own } = await page.evaluate(async (index) => {
      await window.tson.chooseCapture(index);
      const s = window.tson.state, c = s.info.captures[index];
      return { px: Array.from(await window.tson.readPixels()), light: s.light, view: s.view, own: c };
    }, i);
    assert.deepEqual([light, view], [own.light, own.view], `capture ${i}: the light and view snap to its own`);
    const r = residuals(px, scale).filter((v) => v !== null).map(Math.abs).sort((a, b) => a - b);
    assert.ok(r.length > 0, `capture ${i}: no texel with a residual`);
    const p95 = r[Math.floor(0.95 * (r.length - 1))];
    assert.ok(p95 < noise / 2, `capture ${i}: 95th percentile |residual| ${p95} ≥ ${noise / 2}`);
  }
  // Dragged off the capture's geometry, the residual is not drawn and the page says why.
  await page.evaluate(() => { window.tson.state.light = { theta: 85.5, phi: 180 }; window.tson.render(); });
  assert.match(await page.textContent('#notice'), /defined only at a capture's own light and view/);
  const off = await page.evaluate(async () => Array.from(await window.tson.readPixels()));
  assert.equal(residuals(off, scale).filter((v) => v !== null).length, 0, 'no residual colours off the capture');
  // Enter snaps back.
  await page.keyboard.press('Enter');
  await page.waitForFunction(() => document.getElementById('notice').textContent === '');
  assert.deepEqual(errors, []);
  await page.close();
});

test('each mode has its legend: scales, the residual diverging, the codes by name', async () => {
  const { page, errors } = await openViewer();
  const legend = async (mode) => {
    await page.evaluate((m) => window.tson.setMode(m), mode);
    return page.evaluate(() => {
      const l = document.getElementById('legend');
      return { mode: l.dataset.mode, text: l.textContent, names: [...l.querySelectorAll('.legend-codes .name')].map((e) => e.textContent), ticks: [...l.querySelectorAll('.tick')].map((e) => e.textContent), bar: Boolean(l.querySelector('canvas.legend-bar')) };
    });
  };
  const model = await legend('model');
  assert.equal(model.mode, 'model');
  assert.match(model.text, /radiance/);
  assert.ok(model.bar && model.ticks.length >= 2, JSON.stringify(model));
  const residual = await legend('residual');
  assert.equal(residual.mode, 'residual');
  assert.match(residual.text, /red: the model brighter than the capture, blue: darker/);
  assert.ok(residual.ticks.includes('0') && residual.ticks.some((t) => t.startsWith('−')), residual.ticks.join(' '));
  const status = await legend('layer:status');
  assert.equal(status.mode, 'layer:status');
  assert.ok(!status.bar, 'codes have no continuous bar');
  for (const name of ['converged', 'iteration_limit', 'singular', 'invalid_input']) assert.ok(status.names.some((t) => t.startsWith(`${['converged', 'iteration_limit', 'singular', 'invalid_input'].indexOf(name)} ${name}`)), `${name}: ${status.names}`);
  const kept = await legend('layer:model');
  for (const name of ['0 lambert', '1 on', '2 tson']) assert.ok(kept.names.some((t) => t.startsWith(name)), `${name}: ${kept.names}`);
  // The status colours are the legend's: every pixel is one of its swatches (or undefined grey).
  const swatches = await page.evaluate(() => { window.tson.setMode('layer:status'); return [...document.querySelectorAll('#legend .swatch')].map((s) => s.style.background); });
  const px = await page.evaluate(async () => { await window.tson.setMode('layer:status'); return Array.from(await window.tson.readPixels()); });
  for (let i = 0; i < px.length / 4; i += 37) {
    const c = `rgb(${px[4 * i]}, ${px[4 * i + 1]}, ${px[4 * i + 2]})`;
    assert.ok(swatches.includes(c), `pixel ${i} ${c} not in ${swatches}`);
  }
  const stderr = await legend('layer:k_stderr');
  assert.match(stderr.text, /^k_stderr: standard error of k/);
  assert.ok(stderr.bar && stderr.ticks.length >= 2, JSON.stringify(stderr));
  assert.deepEqual(errors, []);
  await page.close();
});

test('a Lambert fit\'s k_stderr, −1 at every texel (k is not fitted), reads as undefined', async () => {
  execFileSync(TSON, ['fit', join(dir, 'set'), '--model', 'lambert', '--out', join(dir, 'rgb-maps'), '--backend', 'cpu'], { stdio: ['ignore', 'pipe', 'inherit'] });
  const rgb = spawn(TSON, ['view', join(dir, 'rgb-maps'), '--port', '0'], { stdio: ['ignore', 'pipe', 'inherit'] });
  try {
    const rgbUrl = await new Promise((resolve, reject) => {
      rgb.stdout.on('data', (d) => { const m = /http:\/\/[^ ]+\//.exec(d.toString()); if (m) resolve(m[0]); });
      rgb.on('exit', (code) => reject(new Error(`tson view exited with ${code}`)));
    });
    const { page, errors } = await watchedPage(browser);
    await page.goto(rgbUrl, { waitUntil: 'load' });
    await page.evaluate(() => window.tson.ready);
    await page.evaluate(() => window.tson.setMode('layer:k_stderr'));
    const text = await page.textContent('#legend');
    assert.match(text, /undefined \(−1\): 2304 of 2304 texels/);
    assert.match(text, /undefined at every texel/);
    assert.doesNotMatch(text, /−1\.0/);
    // Drawn in the undefined grey, which the legend's swatch shows.
    const px = await page.evaluate(async () => Array.from(await window.tson.readPixels()));
    for (let i = 0; i < px.length / 4; i += 41) assert.deepEqual(px.slice(4 * i, 4 * i + 3), [128, 128, 128], `pixel ${i}`);
    assert.equal(await page.evaluate(() => document.querySelector('#legend .swatch').style.background), 'rgb(128, 128, 128)');
    assert.deepEqual(errors, []);
    await page.close();
  } finally {
    rgb.kill();
  }
});

test('plots and disks have axes, ticks, units and labels, crisp at a device-pixel ratio of 2', async () => {
  const page = await browser.newPage({ deviceScaleFactor: 2 });
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  await page.goto(url, { waitUntil: 'load' });
  await page.evaluate(() => window.tson.ready);
  await page.evaluate(() => window.tson.pickTexel(20, 30));
  const drawn = await page.evaluate(() => Object.fromEntries(['in-plane', 'texel-disk', 'light-disk', 'view-disk', 'sample'].map((id) => {
    const c = document.getElementById(id);
    return [id, { axes: c.dataset.axes ? JSON.parse(c.dataset.axes) : null, width: c.width, css: c.clientWidth }];
  })));
  for (const [id, d] of Object.entries(drawn)) assert.equal(d.width, 2 * d.css, `${id}: ${d.width} device pixels over ${d.css} CSS pixels`);
  const plane = drawn['in-plane'].axes;
  assert.match(plane.x.label, /signed θr \(°\)/);
  assert.match(plane.y.label, /radiance/);
  assert.ok(plane.x.ticks.includes('0°') && plane.x.ticks.includes('−90°') && plane.y.ticks.length >= 2, JSON.stringify(plane));
  assert.match(plane.source, /source side/);
  const disk = drawn['texel-disk'].axes;
  assert.deepEqual(disk.rings, ['30°', '60°', '90°']);
  assert.match(disk.colourBar.label, /radiance/);
  assert.ok(disk.colourBar.ticks.length >= 2);
  // The hemisphere is drawn whole at the display's pixels: π r² of them, r = 100 CSS pixels × 2.
  assert.ok(Math.abs(disk.pixels - Math.PI * 200 * 200) < 0.01 * Math.PI * 200 * 200, `${disk.pixels} pixels`);
  for (const id of ['light-disk', 'view-disk']) {
    assert.deepEqual(drawn[id].axes.rings, ['30°', '60°', '90°']);
    assert.ok(drawn[id].axes.azimuths.includes('φ 0°'));
  }
  assert.deepEqual(errors, []);
  await page.close();
});

test('keys step through captures and modes; the image and the view are saved', async () => {
  const { page, errors } = await openViewer();
  await page.locator('body').click({ position: { x: 5, y: 5 } });
  await page.keyboard.press('ArrowRight');
  await page.waitForFunction(() => window.tson.state.capture === 0);
  const snapped = await page.evaluate(() => { const s = window.tson.state; return [s.light, s.view, s.info.captures[0].light, s.info.captures[0].view]; });
  assert.deepEqual(snapped.slice(0, 2), snapped.slice(2));
  await page.keyboard.press('ArrowRight');
  await page.waitForFunction(() => window.tson.state.capture === 1);
  await page.keyboard.press('ArrowDown');
  await page.waitForFunction(() => window.tson.state.mode === 'capture');
  const [png] = await Promise.all([page.waitForEvent('download'), page.keyboard.press('s')]);
  const pngPath = join(dir, 'saved.png');
  await png.saveAs(pngPath);
  const bytes = readFileSync(pngPath);
  assert.deepEqual([...bytes.subarray(1, 4)].map((b) => String.fromCharCode(b)).join(''), 'PNG');
  // The PNG is what is shown: the canvas's own pixels.
  const { width, pixels } = await page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    return { width: img.width, pixels: img.width * img.height };
  }, bytes.toString('base64'));
  assert.equal(width, await page.evaluate(() => document.getElementById('sample').width));
  assert.ok(pixels > 0);
  const [json] = await Promise.all([page.waitForEvent('download'), page.keyboard.press('j')]);
  const view = JSON.parse(readFileSync(await json.path(), 'utf8'));
  const state = await page.evaluate(() => ({ light: window.tson.state.light, view: window.tson.state.view }));
  assert.equal(view.format, 'tson-view/1');
  assert.deepEqual([view.light, view.view, view.mode, view.capture.index], [state.light, state.view, 'capture', 1]);
  assert.deepEqual(errors, []);
  await page.close();
});

test('the maps refresh when they are refitted', async () => {
  const { page, errors } = await openViewer();
  const maps = join(dir, 'maps', 'maps.exr');
  copyFileSync(join(dir, 'brick-maps', 'maps.exr'), `${maps}.new`);
  renameSync(`${maps}.new`, maps);
  await page.waitForFunction(() => (window.tson.state.refreshes || 0) >= 1, null, { timeout: 10000 });
  assert.deepEqual(errors, []);
  await page.close();
});

function get(path, host) {
  return new Promise((resolve, reject) => {
    const u = new URL(url);
    const req = http.request({ host: u.hostname, port: u.port, path, headers: host ? { Host: host } : {} }, (res) => { res.resume(); resolve(res.statusCode); });
    req.on('error', reject);
    req.end();
  });
}

test('the server serves the shaders byte for byte and refuses the rest', async () => {
  const served = await (await fetch(new URL('/shaders/oren_nayar.wgsl', url))).text();
  assert.equal(served, readFileSync(new URL('../../shaders/oren_nayar.wgsl', import.meta.url), 'utf8'));
  for (const path of ['/shaders/../Cargo.toml', '/shaders/%2e%2e%2fCargo.toml', '/shaders/..%2F..%2Fetc%2Fpasswd', '//etc/passwd', '/%2Fetc%2Fpasswd', '/shaders/nothere.wgsl', '/api/layer/nothere', '/api/texel/999/0']) {
    assert.equal(await get(path), 404, path);
  }
  for (const host of ['evil.example', 'evil.example:80', 'localhost.evil.example', '10.0.0.1']) {
    assert.equal(await get('/', host), 403, host);
  }
  assert.equal(await get('/', 'localhost'), 200);
});

test('on every interface the page works through the token of its URL', async () => {
  const open = spawn(TSON, ['view', join(dir, 'maps'), '--bind', '0.0.0.0', '--port', '0'], { stdio: ['ignore', 'pipe', 'ignore'] });
  let secure;
  try {
    const tokenUrl = await new Promise((resolve, reject) => {
      open.stdout.on('data', (d) => { const m = /http:\/\/[^ ]+\//.exec(d.toString()); if (m) resolve(m[0]); });
      open.on('exit', (code) => reject(new Error(`tson view exited with ${code}`)));
    });
    const { host, origin, pathname, port } = new URL(tokenUrl);
    assert.ok(!host.startsWith('0.0.0.0') && /^\/[A-Za-z0-9_-]{22,}\/$/.test(pathname), tokenUrl);
    // Plain HTTP to an address that is not loopback is no secure context, so no WebGPU: the page
    // says what to do (unless the printed address is loopback, the machine having no other).
    if (!['127.0.0.1', '[::1]'].includes(new URL(tokenUrl).hostname)) {
      const plain = await browser.newPage();
      await plain.goto(tokenUrl, { waitUntil: 'load' });
      await plain.waitForFunction(() => document.getElementById('message').textContent.length > 0);
      assert.match(await plain.textContent('#message'), /secure.*ssh -L.*unsafely-treat-insecure-origin-as-secure/s);
      await plain.close();
    }
    // Told to treat the origin as secure, the browser runs the page, every fetch through the token.
    secure = await chromium.launch({ executablePath: CHROMIUM, args: [...FLAGS, `--unsafely-treat-insecure-origin-as-secure=${origin}`], headless: true });
    const { page, errors } = await watchedPage(secure);
    const answered = [];
    page.on('response', (r) => answered.push([new URL(r.url()).pathname, r.status()]));
    await page.goto(tokenUrl, { waitUntil: 'load' });
    await page.evaluate(() => window.tson.ready);
    // A layer, a capture and a texel's plots: every kind of fetch the page makes.
    await page.selectOption('#mode', 'layer:sigma');
    await page.waitForFunction(() => window.tson.state.layer === 'sigma');
    await page.selectOption('#mode', 'capture');
    await page.waitForFunction(() => /^capture, capture \d+/.test(document.getElementById('status').textContent));
    const plot = await page.evaluate(() => window.tson.pickTexel(20, 30));
    assert.equal(plot.curve.length, 179);
    assert.deepEqual(errors, []);
    for (const kind of ['viewer.js', 'api/info', 'api/texels', 'api/layer/sigma', 'api/capture/', 'api/texel/20/30', 'shaders/eval.wgsl']) {
      assert.ok(answered.some(([path]) => path.startsWith(`${pathname}${kind}`)), `${kind} not fetched: ${JSON.stringify(answered)}`);
    }
    for (const [path, status] of answered) {
      assert.ok(path.startsWith(pathname) && status === 200, `${path}: ${status}`);
    }
    // Without the token: refused.
    const status = await new Promise((resolve, reject) => {
      http.get({ host: '127.0.0.1', port, path: '/api/info' }, (res) => { res.resume(); resolve(res.statusCode); }).on('error', reject);
    });
    assert.equal(status, 403);
  } finally {
    await secure?.close();
    open.kill();
  }
});

test('without WebGPU the page says so and how to get it', async () => {
  const plain = await chromium.launch({ executablePath: CHROMIUM, args: FLAGS.filter((f) => !f.includes('webgpu') && !f.includes('Vulkan')), headless: true });
  try {
    const page = await plain.newPage();
    await page.goto(url, { waitUntil: 'load' });
    await page.waitForFunction(() => document.getElementById('message').textContent.length > 0);
    assert.match(await page.textContent('#message'), /WebGPU/);
    assert.match(await page.textContent('#message'), /enable-unsafe-webgpu|Chrome/);
  } finally {
    await plain.close();
  }
});
