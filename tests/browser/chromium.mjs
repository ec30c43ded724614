// Headless Chromium (Debian's, never a downloaded one) with the flags that run WebGPU on
// SwiftShader without a GPU, and a page that records every console error, page error and failed
// request.
import { chromium } from 'playwright-core';

export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

export const FLAGS = [
  // No network beyond loopback: without these Chromium keeps trying to reach its own services.
  '--headless=new', '--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking',
  '--disable-component-update', '--disable-sync',
  // WebGPU is off by default on Linux (requestAdapter returns null without the first flag); a
  // canvas needs Vulkan on SwiftShader and a GL beside it, or configuring it fails. Chromium keeps
  // only the last --enable-features, so this one replaces Playwright's own list.
  '--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-vulkan=swiftshader', '--use-angle=swiftshader',
];

export async function launch() {
  return chromium.launch({ executablePath: CHROMIUM, args: FLAGS, headless: true });
}

/// A new page and the list its errors collect into.
export async function watchedPage(browser) {
  const page = await browser.newPage();
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(`console: ${m.text()}`); });
  page.on('pageerror', (e) => errors.push(`page error: ${e.message}`));
  page.on('requestfailed', (r) => errors.push(`request failed: ${r.url()} (${r.failure()?.errorText})`));
  return { page, errors };
}
