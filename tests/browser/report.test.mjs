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
    } finally {
      await browser.close();
    }
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
