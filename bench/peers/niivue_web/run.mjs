// The browser side of bench/render_web.sh: one page in headless Chromium (puppeteer-core from
// web/node_modules), with the GL chosen the same way for niivue and for boldcast's web player.
//
//   node run.mjs niivue BASE_URL STRUCT.nii.gz [OVERLAY4D.nii.gz] [--frames N] [--animate] [--cal MIN,MAX] [--gl G]
//       BASE_URL serves bench/peers/niivue/index.html and niivue.umd.js (from @niivue/niivue's dist)
//       beside the NIfTI files; prints niivue's JSON (fps over the whole orbit, load_ms, renderer).
//   node run.mjs boldcast PAGE_URL [--gl G] [--shot OUT.png] [--timeout S]
//       PAGE_URL is the web player in scripted mode (?frames=..&shot=1...); prints #boldcast-stats
//       (its JSON) and writes the #boldcast-shot PNG; exits 1 with #boldcast-error's text.
//   G: llvmpipe (ANGLE over EGL on Mesa, the default) or swiftshader. Real time: no virtual time.
import {createRequire} from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import {fileURLToPath} from 'node:url';

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..', '..');
const puppeteer = createRequire(path.join(repo, 'web', 'package.json'))('puppeteer-core');
const argv = process.argv.slice(2);
const opt = (k, d) => { const i = argv.indexOf(k); return i >= 0 ? argv[i + 1] : d; };
const valued = ['--frames', '--cal', '--gl', '--shot', '--timeout'];
const pos = argv.filter((a, i) => !a.startsWith('--') && !(i > 0 && valued.includes(argv[i - 1])));
const [what, url, ...files] = pos;
const glName = opt('--gl', 'llvmpipe');
const gl = {llvmpipe: ['--use-gl=angle', '--use-angle=gl-egl'], swiftshader: ['--use-angle=swiftshader', '--enable-unsafe-swiftshader']}[glName];
if (!gl || !['niivue', 'boldcast'].includes(what) || !url) {
  console.error('usage: node run.mjs niivue BASE_URL STRUCT [OVERLAY] [--frames N] [--animate] [--cal A,B] [--gl llvmpipe|swiftshader]\n' +
                '       node run.mjs boldcast PAGE_URL [--gl llvmpipe|swiftshader] [--shot OUT.png] [--timeout S]');
  process.exit(2);
}
const userDir = fs.mkdtempSync(path.join(os.tmpdir(), 'boldcast-bench-chromium.'));
const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium', headless: true, userDataDir: userDir, protocolTimeout: 600000,
  args: ['--headless=new', '--no-sandbox', '--ignore-gpu-blocklist', '--disable-background-networking', '--disable-component-update',
         '--disable-sync', '--no-first-run', ...gl],
});
let rc = 0;
try {
  const page = await browser.newPage();
  const logs = [];
  page.on('console', (m) => { if (m.type() === 'error') logs.push(m.text()); });
  page.on('pageerror', (e) => logs.push(`uncaught: ${e.message}`));
  await page.setViewport({width: 512, height: 512, deviceScaleFactor: 1});
  if (what === 'niivue') {
    await page.goto(new URL('index.html', url).href);
    const [calMin, calMax] = opt('--cal', '2,6').split(',').map(Number);
    const res = await page.evaluate(async (a) => await window.bench(...a),
      [files[0], files[1] || null, parseInt(opt('--frames', '20')), argv.includes('--animate'), calMin, calMax]);
    console.log(JSON.stringify({...res, gl: glName}));
  } else {
    await page.goto(url);
    const ms = 1000 * Number(opt('--timeout', '300'));
    try {
      await page.waitForFunction(() => document.getElementById('boldcast-error')?.textContent.trim() ||
                                       document.getElementById('boldcast-stats')?.textContent.trim(), {timeout: ms, polling: 100});
    } catch {
      throw new Error(`no #boldcast-stats in ${ms / 1000} s${logs.length ? `; console: ${logs.slice(-5).join(' | ')}` : ''}`);
    }
    const r = await page.evaluate(() => {
      const sh = document.getElementById('boldcast-shot');
      return {error: document.getElementById('boldcast-error')?.textContent.trim() || '',
              stats: document.getElementById('boldcast-stats')?.textContent.trim() || '',
              shot: sh ? (sh.src || sh.textContent || '').trim() : '',
              isolated: self.crossOriginIsolated};
    });
    if (r.error) throw new Error(`page: ${r.error}`);
    const stats = JSON.parse(r.stats);
    if (stats.error) throw new Error(`page: ${stats.error}`);
    const m = r.shot.match(/^data:image\/png;base64,(.*)$/s);
    if (opt('--shot')) {
      if (!m) throw new Error('no PNG in #boldcast-shot (add shot=1)');
      fs.writeFileSync(opt('--shot'), Buffer.from(m[1], 'base64'));
    }
    console.log(JSON.stringify({...stats, cross_origin_isolated: r.isolated, gl: glName}));
  }
} catch (e) {
  console.error(`error: ${what} ${url}: ${e.message}`);
  rc = 1;
} finally {
  await browser.close();
  fs.rmSync(userDir, {recursive: true, force: true});
}
process.exit(rc);
