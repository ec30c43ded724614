// The viewer's frame rate (a benchmark, not a test): frames per second of the relit sample at
// canvas sizes 512 × 512 and 1024 × 1024 (two frames in flight, every frame finished, the light
// moving every frame), in headless Chromium (SwiftShader's software WebGPU here). Usage: TSON_BIN=… node bench_viewer.mjs [SIZE]
// where SIZE is the simulated sample's texels per side (default 512).
import { execFileSync, spawn } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

import { launch, watchedPage } from './chromium.mjs';

const TSON = process.env.TSON_BIN;
const texels = process.argv[2] || '512';
const dir = mkdtempSync(join(tmpdir(), 'tson-bench-viewer-'));
const run = (...args) => execFileSync(TSON, args, { stdio: ['ignore', 'pipe', 'inherit'] });
run('simulate', '--preset', 'mixed', '--size', texels, '--out', join(dir, 'set'));
run('fit', join(dir, 'set'), '--out', join(dir, 'maps'), '--rgb');
const server = spawn(TSON, ['view', join(dir, 'maps'), '--port', '0'], { stdio: ['ignore', 'pipe', 'inherit'] });
const url = await new Promise((resolve) => server.stdout.on('data', (d) => { const m = /http:\/\/[^ ]+\//.exec(d.toString()); if (m) resolve(m[0]); }));
const browser = await launch();
try {
  const { page } = await watchedPage(browser);
  await page.goto(url, { waitUntil: 'load' });
  const adapter = await page.evaluate(async () => { await window.tson.ready; const a = await navigator.gpu.requestAdapter(); return a.info ? `${a.info.vendor} ${a.info.architecture}` : 'unknown'; });
  const result = { texels: `${texels}×${texels}`, adapter };
  for (const size of [512, 1024]) {
    const runs = [];
    for (let r = 0; r < 3; r++) runs.push(await page.evaluate((s) => window.tson.benchmark(s, 40), size));
    runs.sort((a, b) => a - b);
    result[`fps_${size}`] = { median: runs[1], min: runs[0], max: runs[2] };
  }
  console.log(JSON.stringify(result));
} finally {
  await browser.close();
  server.kill();
  rmSync(dir, { recursive: true, force: true });
}
