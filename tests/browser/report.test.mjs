// `tson report` opens in headless Chromium with every image loaded, no console error, no request
// leaving the folder (the page works offline).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, writeFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';

import { launch, watchedPage } from './chromium.mjs';

const TSON = process.env.TSON_BIN;

test('the report loads every figure with no error', async () => {
  assert.ok(TSON, 'TSON_BIN must name the tson binary');
  const dir = mkdtempSync(join(tmpdir(), 'tson-report-'));
  try {
    const run = (...args) => execFileSync(TSON, args, { stdio: ['ignore', 'pipe', 'inherit'] });
    run('simulate', '--preset', 'smooth-tile', '--size', '32', '--out', join(dir, 'set'));
    run('fit', join(dir, 'set'), '--out', join(dir, 'maps'), '--backend', 'cpu');
    // A points file: the paper's kind of measurement, one incident direction in the plane.
    const rows = ['theta_i,phi_i,theta_r,phi_r,value'];
    for (let t = -80; t <= 80; t += 10) rows.push(`37.4,180,${Math.abs(t)},${t >= 0 ? 180 : 0},${1 + 0.01 * t + (t === -40 ? 2 : 0)}`);
    writeFileSync(join(dir, 'points.csv'), rows.join('\n') + '\n');
    run('report', join(dir, 'maps'), join(dir, 'set'), join(dir, 'points.csv'), '--out', join(dir, 'report'), '--backend', 'cpu');

    const browser = await launch();
    try {
      const { page, errors } = await watchedPage(browser);
      await page.setViewportSize({ width: 1400, height: 900 });
      const outside = [];
      page.on('request', (r) => { if (!r.url().startsWith(pathToFileURL(join(dir, 'report')).href)) outside.push(r.url()); });
      await page.goto(pathToFileURL(join(dir, 'report', 'index.html')).href, { waitUntil: 'load' });
      const images = await page.$$eval('img', (imgs) => imgs.map((i) => ({ src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0 })));
      assert.ok(images.length >= 10, `only ${images.length} images`);
      const broken = images.filter((i) => !i.ok).map((i) => i.src);
      assert.deepEqual(broken, [], `broken images: ${broken.join(', ')}`);
      assert.deepEqual(errors, []);
      assert.deepEqual(outside, [], 'requests outside the report folder');
      const sections = await page.$$eval('section h2', (h) => h.map((e) => e.textContent));
      assert.equal(sections.length, 3, sections.join(' | '));
      // The fit and the capture set under the sample's name, the points file under its own.
      assert.deepEqual(sections, ['smooth-tile (maps)', 'smooth-tile (captures)', 'points.csv (points)']);
      const text = await page.evaluate(() => document.body.innerText);
      // Paths relative to the report, never this machine's absolute ones.
      assert.ok(!text.includes(dir), 'an absolute path on the page');
      assert.doesNotMatch(text, /(^|\s)\/[A-Za-z]/m, 'an absolute path on the page');
      assert.match(text, /capture set\s+\.\.\/set \(69 captures\)/);
      // Numbers to their precision (no more than four significant figures after the point: a
      // float printed with all its digits has many more), no raw JSON.
      const long = text.match(/\b0\.0*[1-9]\d{4,}|\b[1-9]\d*\.\d{5,}/g);
      assert.equal(long, null, `unformatted numbers: ${long}`);
      assert.doesNotMatch(text, /[{}]/, 'raw JSON on the page');
      assert.match(text, /status \(texels\)\s+converged 1024/);
      // Each map drawn larger than its preview, with its scale's title, and the maps side by side.
      const maps = await page.$$eval('.maps figure', (f) => f.map((e) => ({ top: e.offsetTop, caption: e.textContent, width: e.querySelector('img').naturalWidth })));
      assert.ok(maps.length >= 9, `${maps.length} maps`);
      assert.ok(maps.every((m) => m.width >= 300), JSON.stringify(maps.map((m) => m.width)));
      assert.ok(new Set(maps.map((m) => m.top)).size <= Math.ceil(maps.length / 3), 'maps not side by side');
      assert.ok(maps.some((m) => /map `sigma`: σ, the facet slope standard deviation \(rad\), viridis from 0\.\d{3,4} to 0\.\d{3,4} \(the 1st to 99th percentile\)/.test(m.caption)), maps.map((m) => m.caption).join(' | '));
      assert.ok(maps.some((m) => /map `status`: the fit's status, a colour per code/.test(m.caption)));
      // Every figure at its own size (never shrunk below what was drawn), nothing wider than the page.
      const sizes = await page.$$eval('img', (imgs) => imgs.map((i) => [i.getAttribute('src'), i.naturalWidth, i.clientWidth]));
      for (const [src, natural, shown] of sizes) assert.equal(shown, natural, `${src}: drawn ${natural} px wide, shown at ${shown}`);
      assert.ok(await page.evaluate(() => document.documentElement.scrollWidth <= window.innerWidth), 'the page scrolls sideways');
    } finally {
      await browser.close();
    }
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
