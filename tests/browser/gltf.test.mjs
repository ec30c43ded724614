// `tson export --to gltf` is valid glTF 2.0 under the Khronos validator (npm gltf-validator): no
// error and no warning, every external resource found, and its summary states the conversion
// error of each texel's fit.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const require = createRequire(import.meta.url);
const validator = require('gltf-validator');
const TSON = process.env.TSON_BIN;

test('the glTF export passes the Khronos validator with no error', async () => {
  assert.ok(TSON, 'TSON_BIN must name the tson binary');
  const dir = mkdtempSync(join(tmpdir(), 'tson-gltf-'));
  try {
    const run = (...args) => execFileSync(TSON, args, { stdio: ['ignore', 'pipe', 'inherit'] });
    run('simulate', '--preset', 'mixed', '--size', '12', '--out', join(dir, 'set'));
    run('fit', join(dir, 'set'), '--rgb', '--out', join(dir, 'maps'), '--backend', 'cpu');
    run('export', join(dir, 'maps'), '--to', 'gltf', '--out', join(dir, 'gltf'));
    const out = join(dir, 'gltf');
    const loaded = [];
    const report = await validator.validateBytes(new Uint8Array(readFileSync(join(out, 'sample.gltf'))), {
      uri: 'sample.gltf',
      externalResourceFunction: async (uri) => {
        loaded.push(uri);
        return new Uint8Array(readFileSync(join(out, decodeURIComponent(uri))));
      },
    });
    assert.equal(report.issues.numErrors, 0, JSON.stringify(report.issues.messages));
    assert.equal(report.issues.numWarnings, 0, JSON.stringify(report.issues.messages));
    assert.deepEqual(loaded.sort(), ['base_color.png', 'metallic_roughness.png', 'quad.bin', 'specular.png']);
    assert.deepEqual(report.info.extensionsUsed, ['KHR_materials_specular']);
    const summary = JSON.parse(readFileSync(join(out, 'export.json'), 'utf8'));
    assert.equal(summary.format, 'tson-export/1');
    assert.equal(summary.conversion_error.texels, 144);
    const e = summary.conversion_error;
    assert.ok(e.median > 0 && e.median <= e.p95 && e.p95 <= e.max && e.max < 1, JSON.stringify(e));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
