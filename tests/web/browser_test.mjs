// The web player in headless Chromium, against the desktop renderer.
//
//   node tests/web/browser_test.mjs --site build-web/site --native build/cmd/boldcast --bcv build/demo/run.bcv
//        [--out DIR (default build-web/test-out)] [--readme-shot] [--only a,b,...] [--panel SELECTOR] [--keep]
//
// Needs node, /usr/bin/chromium, and puppeteer-core + pngjs in web/node_modules (npm ci in web/).
// It builds a scratch site (links to the site's files, demo.bcv -> BCV, a corrupted and a truncated
// copy), serves it with web/serve.py on free ports (one normal, one --no-range), and drives Chromium
// headless on Mesa llvmpipe through ANGLE (no X server). Tests, printed TAP-like (ok N - name /
// not ok N - name: reason); exit 1 on any failure, 77 (skipped, with the reason) when chromium,
// the site or the packages are missing:
//   a  the first WebGL2 frame matches `boldcast render` (the CPU renderer) within the desktop GL
//      tests' tolerance (tests/player_gl/test_gl_render.cpp, "images agree with the CPU renderer":
//      mean |delta| <= 0.25, 99th percentile <= 4 levels), over RGB
//   b  the CPU-fallback frame (backend=cpu) is byte-identical to the desktop CPU image (RGB)
//   c  playback advances: press #play (or Space), 5 s later #time and the step text changed
//      (#time-label, or #time-text as the page names it)
//   d  skip=0 and the default (skip on) give byte-identical shots on both backends
//   e  a corrupted / truncated / missing .bcv and a server without Range (--no-range, a file past
//      the size the page takes whole) show their error in #boldcast-error within 20 s, naming the
//      file and the problem
//   f  a one-finger touch drag across the canvas changes the azimuth (window.boldcast.state(), or
//      the URL that #copy-link puts in the address bar)
//   g  a 1280x800 screenshot of the page with the demo loaded (the README's scene) -> OUT/page.png
//      (--readme-shot also copies it to docs/img/web-player.png)
//   h  the panel does not cover the canvas (#view) at 390x844 and 844x390
// The desktop reference is `boldcast render BCV -o ref.rgba` (raw premultiplied RGBA, row 0 at the
// top). When the build still writes another format for .rgba, it falls back to ref.png (straight
// alpha, premultiplied back here), and test b then allows 1 level of re-premultiplying rounding and
// says so in its name.
import {createRequire} from 'node:module';
import {spawn, spawnSync} from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import {fileURLToPath} from 'node:url';

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
const argv = process.argv.slice(2);
const opt = (k, d) => { const i = argv.indexOf(k); return i >= 0 && i + 1 < argv.length ? argv[i + 1] : d; };
const flag = (k) => argv.includes(k);
const skip = (why) => { console.log(`1..0 # SKIP ${why}`); process.exit(77); };
const die = (why) => { console.error(`error: ${why}`); process.exit(2); };

if (!opt('--site') || !opt('--native') || !opt('--bcv'))
  die('usage: node tests/web/browser_test.mjs --site SITE --native BOLDCAST --bcv RUN.bcv [--out DIR] [--readme-shot] [--only a,b]');
const site = path.resolve(opt('--site'));
const native = path.resolve(opt('--native'));
const bcv = path.resolve(opt('--bcv'));
const outDir = path.resolve(opt('--out', path.join(repo, 'build-web', 'test-out')));
const only = opt('--only') ? new Set(opt('--only').split(',')) : null;
const chromium = process.env.CHROMIUM || '/usr/bin/chromium';
if (!fs.existsSync(chromium)) skip(`no ${chromium} (apt-get install -y chromium)`);
if (!fs.existsSync(path.join(site, 'index.html')) || !fs.existsSync(path.join(site, 'boldcast.js')))
  skip(`no site in ${site} (index.html, boldcast.js): build it with ./run web`);
if (!fs.existsSync(native)) die(`no ${native}: build boldcast first`);
if (!fs.existsSync(bcv)) die(`no ${bcv}: run ./run demo first`);
let puppeteer, PNG;
try {
  const req = createRequire(path.join(repo, 'web', 'package.json'));
  puppeteer = req('puppeteer-core');
  PNG = req('pngjs').PNG;
} catch (e) {
  skip(`puppeteer-core / pngjs not in web/node_modules (cd web && npm ci): ${e.message.split('\n')[0]}`);
}

const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'boldcast-web-test.'));
const cleanups = [];
const cleanup = () => { for (const f of cleanups.splice(0).reverse()) { try { f(); } catch {} } };
process.on('exit', cleanup);
for (const s of ['SIGINT', 'SIGTERM']) process.on(s, () => { cleanup(); process.exit(130); });
if (!flag('--keep')) cleanups.push(() => fs.rmSync(tmp, {recursive: true, force: true}));

// ---- the scratch site: the real site's entries linked in, plus the test files.
const scratch = path.join(tmp, 'site');
fs.mkdirSync(scratch);
for (const e of fs.readdirSync(site)) fs.symlinkSync(path.join(site, e), path.join(scratch, e));
const rmIf = (p) => { try { fs.unlinkSync(p); } catch {} };
rmIf(path.join(scratch, 'demo.bcv'));
fs.symlinkSync(bcv, path.join(scratch, 'demo.bcv'));
const whole = fs.readFileSync(bcv);
// The section table (formats/include/boldcast/bcv_layout.h): header at 0, table at table_offset,
// section_count entries of 64 bytes (kind u32 @0, offset u64 @8, size u64 @16).
const tableOff = Number(whole.readBigUInt64LE(24)), nSections = whole.readUInt32LE(32);
const sections = [];
for (let i = 0; i < nSections; i++) {
  const e = tableOff + 64 * i;
  sections.push({kind: whole.readUInt32LE(e), index: whole.readUInt32LE(e + 4),
                 offset: Number(whole.readBigUInt64LE(e + 8)), size: Number(whole.readBigUInt64LE(e + 16))});
}
// The structural volume (kind 2): needed before the first frame, so its checksum is checked at once.
const victim = sections.find((s) => s.kind === 2) || sections.reduce((a, b) => (b.size > a.size ? b : a));
const corrupt = Buffer.from(whole);
corrupt[victim.offset + Math.floor(victim.size / 2)] ^= 0x5a;
fs.writeFileSync(path.join(scratch, 'corrupt.bcv'), corrupt);
fs.writeFileSync(path.join(scratch, 'truncated.bcv'), whole.subarray(0, Math.floor(whole.length / 2)));
// The page takes a small file whole from a server that ignores Range (js/loader.js,
// WHOLE_BODY_LIMIT), so the no-Range case needs a file past that limit: the demo, then zeros
// (sparse) up to the limit + 1 MiB.
let wholeLimit = 64 << 20;
try {
  const m = fs.readFileSync(path.join(site, 'js', 'loader.js'), 'utf8').match(/WHOLE_BODY_LIMIT\s*=\s*(\d+)\s*<<\s*(\d+)/);
  if (m) wholeLimit = Number(m[1]) * 2 ** Number(m[2]);
} catch {}
fs.writeFileSync(path.join(scratch, 'big.bcv'), whole);
fs.truncateSync(path.join(scratch, 'big.bcv'), Math.max(wholeLimit, whole.length) + (1 << 20));

// ---- servers
async function serve(...flags) {
  const p = spawn('python3', [path.join(repo, 'web', 'serve.py'), scratch, '--port', '0', ...flags],
                  {stdio: ['ignore', 'pipe', 'pipe']});
  cleanups.push(() => p.kill('SIGINT'));
  let err = '';
  p.stderr.on('data', (d) => { err += d; });
  return await new Promise((resolve, reject) => {
    let out = '';
    const t = setTimeout(() => reject(new Error(`serve.py did not start: ${err}`)), 10000);
    p.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/at (http:\/\/127\.0\.0\.1:\d+\/)/);
      if (m) { clearTimeout(t); resolve(m[1]); }
    });
    p.on('exit', (c) => reject(new Error(`serve.py exited ${c}: ${err}`)));
  });
}
const base = await serve();
const baseNoRange = await serve('--no-range');

// ---- the desktop reference
function reference(name, extra) {
  const size = 256;
  const args = ['render', bcv, '--size', `${size}x${size}`, '--time', '17', '--azimuth', '-60', '--elevation', '15', ...extra];
  const rgba = path.join(tmp, `${name}.rgba`);
  let r = spawnSync(native, [...args, '-o', rgba], {encoding: 'utf8'});
  if (r.status === 0 && fs.statSync(rgba).size === size * size * 4)
    return {w: size, h: size, px: fs.readFileSync(rgba), exact: true};
  // Not raw RGBA yet (OpenImageIO writes an SGI image for .rgba): the PNG holds straight alpha.
  const png = path.join(tmp, `${name}.png`);
  r = spawnSync(native, [...args, '-o', png], {encoding: 'utf8'});
  if (r.status !== 0) throw new Error(`boldcast render failed: ${r.stderr}`);
  const im = PNG.sync.read(fs.readFileSync(png));
  const px = Buffer.from(im.data);
  for (let i = 0; i < px.length; i += 4) {
    const a = px[i + 3];
    for (let c = 0; c < 3; c++) px[i + c] = Math.round((px[i + c] * a) / 255);
  }
  return {w: im.width, h: im.height, px, exact: false};
}

// Channel differences over RGB: mean, 99th percentile and largest |delta| (as tests/player_gl's Diff).
function diff(a, b) {
  if (a.w !== b.w || a.h !== b.h) return {size: `${a.w}x${a.h} vs ${b.w}x${b.h}`, mean: Infinity, p99: 255, max: 255};
  const hist = new Array(256).fill(0);
  let sum = 0, n = 0;
  for (let i = 0; i < a.px.length; i += 4)
    for (let c = 0; c < 3; c++) { const d = Math.abs(a.px[i + c] - b.px[i + c]); hist[d]++; sum += d; n++; }
  const need = Math.ceil(0.99 * n);
  let seen = 0, p99 = -1, max = 0;
  for (let d = 0; d < 256; d++) { seen += hist[d]; if (p99 < 0 && seen >= need) p99 = d; if (hist[d]) max = d; }
  return {mean: sum / n, p99, max};
}
// Fraction of pixels with any colour: two blank images must not pass as "identical".
const covered = (im) => { let k = 0; for (let i = 0; i < im.px.length; i += 4) if (im.px[i] | im.px[i + 1] | im.px[i + 2]) k++; return k / (im.w * im.h); };
const fmt = (d) => d.size ? `sizes differ (${d.size})` : `mean ${d.mean.toFixed(3)}, p99 ${d.p99}, max ${d.max}`;

// ---- the browser
const userDir = fs.mkdtempSync(path.join(tmp, 'chromium-'));
const browser = await puppeteer.launch({
  executablePath: chromium, headless: true, userDataDir: userDir, protocolTimeout: 180000,
  args: ['--headless=new', '--no-sandbox', '--use-gl=angle', '--use-angle=gl-egl', '--ignore-gpu-blocklist',
         '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run'],
});
cleanups.push(() => browser.process()?.kill('SIGKILL'));

// A fresh context and page, with its console errors kept for failure messages.
async function newPage(viewport = {width: 800, height: 800}) {
  const ctx = await browser.createBrowserContext();
  const page = await ctx.newPage();
  page.consoleErrors = [];
  page.on('console', (m) => { if (m.type() === 'error') page.consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => page.consoleErrors.push(`uncaught: ${e.message}`));
  page.on('requestfailed', (r) => page.consoleErrors.push(`request failed: ${r.url()} ${r.failure()?.errorText}`));
  await page.setViewport({deviceScaleFactor: 1, ...viewport});
  page.done = async () => { await ctx.close(); };
  return page;
}
const consoleNote = (page) => (page.consoleErrors.length ? ` [page console: ${page.consoleErrors.slice(-5).join(' | ')}]` : '');

// Waits for the scripted run's result: #boldcast-stats filled or #boldcast-error set.
async function waitResult(page, ms) {
  await page.waitForFunction(() => {
    const e = document.getElementById('boldcast-error'), s = document.getElementById('boldcast-stats');
    return (e && e.textContent.trim()) || (s && s.textContent.trim());
  }, {timeout: ms, polling: 100});
  return await page.evaluate(() => {
    const e = document.getElementById('boldcast-error'), s = document.getElementById('boldcast-stats');
    const sh = document.getElementById('boldcast-shot');
    const shot = sh ? (sh.src || sh.href || sh.textContent || '').trim() : '';
    return {error: e ? e.textContent.trim() : '', stats: s ? s.textContent.trim() : '', shot};
  });
}

async function scripted(params, backend) {
  const q = new URLSearchParams({frames: '1', size: '256', shot: '1', time: '17', azimuth: '-60', elevation: '15', backend, ...params});
  const page = await newPage();
  try {
    await page.goto(`${base}index.html?${q}`);
    let r;
    try { r = await waitResult(page, 60000); } catch (e) { throw new Error(`no #boldcast-stats or #boldcast-error in 60 s${consoleNote(page)}`); }
    if (r.error) throw new Error(`page error: ${r.error}${consoleNote(page)}`);
    let stats;
    try { stats = JSON.parse(r.stats); } catch { throw new Error(`#boldcast-stats is not JSON: ${r.stats.slice(0, 200)}`); }
    if (stats.error) throw new Error(`stats error: ${stats.error}`);
    const m = r.shot.match(/^data:image\/png;base64,(.*)$/s);
    if (!m) throw new Error(`#boldcast-shot holds no PNG data URL (${r.shot.slice(0, 40) || 'empty'})`);
    const im = PNG.sync.read(Buffer.from(m[1], 'base64'));
    for (let i = 3; i < im.data.length; i += 4)
      if (im.data[i] !== 255) throw new Error(`shot alpha is ${im.data[i]} at pixel ${(i - 3) / 4}, want 255`);
    return {stats, im: {w: im.width, h: im.height, px: im.data}};
  } finally { await page.done(); }
}

function checkStats(s, backend, wantSkip) {
  for (const k of ['frames', 'width', 'height', 'fps_median', 'ms_per_frame', 'rays', 'samples_total', 'samples_per_ray_mean',
                   'bricks_visible_fraction', 'zero_opacity_samples', 'skip', 'ert', 'backend', 'renderer', 'open_to_first_frame_ms'])
    if (!(k in s)) throw new Error(`stats JSON lacks "${k}": ${JSON.stringify(s).slice(0, 300)}`);
  if (s.backend !== backend) throw new Error(`stats backend "${s.backend}", asked for ${backend}`);
  if (s.frames !== 1 || s.width !== 256 || s.height !== 256) throw new Error(`stats frames/width/height ${s.frames}/${s.width}/${s.height}, want 1/256/256`);
  if (s.skip !== wantSkip) throw new Error(`stats skip ${s.skip}, want ${wantSkip}`);
  if (!(s.fps_median > 0) || !(s.open_to_first_frame_ms > 0)) throw new Error(`stats fps_median ${s.fps_median}, open_to_first_frame_ms ${s.open_to_first_frame_ms}`);
}

// ---- the tests
let n = 0, failed = 0;
async function test(id, name, fn) {
  if (only && !only.has(id)) return;
  n++;
  const t0 = Date.now();
  try {
    const note = await fn();
    console.log(`ok ${n} - ${id}: ${name}${note ? ` (${note})` : ''} [${((Date.now() - t0) / 1000).toFixed(1)} s]`);
  } catch (e) {
    failed++;
    console.log(`not ok ${n} - ${id}: ${name}: ${String(e.message || e).replace(/\n/g, ' ')}`);
  }
}
const must = (cond, why) => { if (!cond) throw new Error(why); };

let ref, refError = '';
try { ref = reference('ref', []); } catch (e) { refError = e.message; }
const getRef = () => { if (!ref) throw new Error(refError); return ref; };
const shots = {};
const minCovered = 0.05;

await test('a', 'first WebGL2 frame matches the desktop CPU renderer (mean <= 0.25, p99 <= 4, as tests/player_gl)', async () => {
  const r = getRef();
  must(covered(r) >= minCovered, `the reference is nearly blank (${(covered(r) * 100).toFixed(1)}% covered)`);
  const {stats, im} = await scripted({}, 'webgl2');
  checkStats(stats, 'webgl2', true);
  shots.webgl2 = im;
  const d = diff(im, r);
  must(d.mean <= 0.25 && d.p99 <= 4, `${fmt(d)} against boldcast render; renderer ${stats.renderer}`);
  return `${fmt(d)}; ${stats.renderer}`;
});

await test('b', `CPU-fallback frame is byte-identical to the desktop CPU image${!ref || ref.exact ? '' : ' (PNG reference: within 1 level, .rgba not raw yet)'}`, async () => {
  const r = getRef();
  const {stats, im} = await scripted({}, 'cpu');
  checkStats(stats, 'cpu', true);
  shots.cpu = im;
  const d = diff(im, r);
  must(covered(im) >= minCovered, `the shot is nearly blank (${(covered(im) * 100).toFixed(1)}% covered)`);
  must(r.exact ? d.max === 0 : d.max <= 1, `${fmt(d)} against boldcast render (${r.exact ? 'raw .rgba' : 'PNG'} reference)`);
  return `${fmt(d)}; ${stats.renderer}`;
});

await test('d', 'skip=0 and skip on give byte-identical shots (webgl2 and cpu)', async () => {
  const notes = [];
  for (const backend of ['webgl2', 'cpu']) {
    const on = shots[backend] || (await scripted({}, backend)).im;
    const {stats, im} = await scripted({skip: '0'}, backend);
    checkStats(stats, backend, false);
    must(covered(on) >= minCovered, `${backend}: the shot is nearly blank`);
    const d = diff(on, im);
    must(d.max === 0, `${backend}: skip on vs off: ${fmt(d)}`);
    notes.push(`${backend} max 0`);
  }
  return notes.join(', ');
});

await test('s', 'stereo pairs (stereo=sbs, anaglyph) match boldcast render --stereo: cpu byte-identical, webgl2 within tolerance', async () => {
  const notes = [];
  for (const [layout, backend] of [['sbs', 'webgl2'], ['anaglyph', 'cpu'], ['sbs', 'cpu'], ['anaglyph', 'webgl2']]) {
    const r = reference(`stereo-${layout}`, ['--stereo', layout]);
    const {stats, im} = await scripted({stereo: layout}, backend);
    checkStats(stats, backend, true);
    must(stats.stereo === layout && stats.eye_separation_mm === 64, `${backend}: stats stereo ${stats.stereo}, eye_separation_mm ${stats.eye_separation_mm}`);
    must(covered(im) >= minCovered, `${layout} on ${backend}: the shot is nearly blank`);
    const d = diff(im, r);
    if (backend === 'cpu') must(r.exact ? d.max === 0 : d.max <= 1, `${layout} on cpu: ${fmt(d)} against boldcast render`);
    else must(d.mean <= 0.25 && d.p99 <= 4, `${layout} on webgl2: ${fmt(d)} against boldcast render`);
    notes.push(`${layout} ${backend} ${fmt(d)}`);
  }
  return notes.join('; ');
});

// Waits until the normal (interactive) page shows the file: window.boldcast.state() answers, or
// (a page without it) the panel knows the steps (#time max > 0) and the loading overlay (#busy) is gone.
async function openPlayer(page, url) {
  await page.goto(url);
  try {
    await page.waitForFunction(() => {
      if (document.getElementById('boldcast-error')?.textContent.trim()) return true;
      if (window.boldcast?.state) return (window.boldcast.state()?.timesteps ?? 0) > 0 && document.getElementById('busy')?.hidden !== false;
      const t = document.getElementById('time'), busy = document.getElementById('busy');
      return t && Number(t.max) > 0 && (!busy || busy.hidden);
    }, {timeout: 60000, polling: 100});
  } catch { throw new Error(`the page did not show the demo in 60 s${consoleNote(page)}`); }
  const err = await page.evaluate(() => document.getElementById('boldcast-error')?.textContent.trim());
  if (err) throw new Error(`page error: ${err}`);
}
// {playing, azimuth, time}: window.boldcast.state() (bc_get() as an object), else the panel's play button and
// the view link that "copy link" writes into the address bar (history.replaceState).
async function state(page) {
  if (await page.evaluate(() => !!window.boldcast?.state)) return await page.evaluate(() => window.boldcast.state());
  must(await page.$('#copy-link'), 'neither window.boldcast.state() nor #copy-link to read the view state from');
  const before = await page.evaluate(() => location.href);
  await page.evaluate(() => document.getElementById('copy-link').click());  // the panel may be collapsed
  await page.waitForFunction((b) => location.href !== b || location.search.includes('azimuth='), {timeout: 5000}, before).catch(() => {});
  return await page.evaluate(() => {
    const q = new URLSearchParams(location.search), play = document.getElementById('play');
    return {azimuth: q.has('azimuth') ? Number(q.get('azimuth')) : NaN, time: Number(q.get('time') ?? NaN),
            playing: play ? play.getAttribute('aria-pressed') === 'true' : undefined, from: 'copy link'};
  });
}
// The step text: #time-label as first specified, #time-text on the page as built.
const stepTextId = (page) => page.evaluate(() => (document.getElementById('time-label') ? 'time-label' : 'time-text'));

await test('c', 'playback advances the time slider (#time) and step text (#time-label or #time-text) within 5 s', async () => {
  const page = await newPage({width: 1280, height: 800});
  try {
    await openPlayer(page, `${base}index.html`);
    const label = await stepTextId(page);
    const read = () => page.evaluate((id) => ({slider: document.getElementById('time')?.value, label: document.getElementById(id)?.textContent.trim()}), label);
    const before = await read();
    must(before.slider !== undefined, 'no #time slider');
    must(before.label !== undefined, `no #${label}`);
    must((await state(page)).playing === false, 'the page is already playing (or says nothing) before play was pressed');
    let how = '#play';
    if (await page.$('#play')) await page.click('#play');
    else { how = 'Space'; await page.focus('#view'); await page.keyboard.press('Space'); }
    await new Promise((r) => setTimeout(r, 5000));
    const after = await read(), st = await state(page);
    must(st.playing, `not playing after ${how}`);
    must(after.slider !== before.slider, `#time stayed ${before.slider} after 5 s (${how})`);
    must(after.label !== before.label, `#${label} stayed "${before.label}" after 5 s (${how})`);
    return `${how}: #time ${before.slider} -> ${after.slider}, "${before.label}" -> "${after.label}"`;
  } finally { await page.done(); }
});

await test('e', 'corrupted, truncated, missing .bcv and a server without Range each show their error', async () => {
  const cases = [
    {file: 'corrupt.bcv', url: base, want: [/corrupt\.bcv/, /checksum mismatch/i]},
    {file: 'truncated.bcv', url: base, want: [/truncated\.bcv/, /truncated|file_size/i]},
    {file: 'missing.bcv', url: base, want: [/missing\.bcv/, /404/]},
    {file: 'big.bcv', url: baseNoRange, want: [/big\.bcv/, /Range/]},
  ];
  const notes = [];
  for (const c of cases) {
    const page = await newPage();
    try {
      await page.goto(`${c.url}index.html?file=${c.file}`);
      try {
        await page.waitForFunction(() => document.getElementById('boldcast-error')?.textContent.trim(), {timeout: 20000, polling: 100});
      } catch { throw new Error(`${c.file}${c.url === baseNoRange ? ' (no Range)' : ''}: no #boldcast-error in 20 s${consoleNote(page)}`); }
      const text = await page.evaluate(() => document.getElementById('boldcast-error').textContent.trim());
      for (const re of c.want) must(re.test(text), `${c.file}: error text "${text}" does not match ${re}`);
      must(!text.includes('\n'), `${c.file}: error text is not one line: "${text}"`);
      notes.push(`"${text.slice(0, 80)}"`);
    } finally { await page.done(); }
  }
  return notes.join('; ');
});

await test('f', 'a one-finger touch drag changes the azimuth', async () => {
  const page = await newPage({width: 844, height: 390, isMobile: true, hasTouch: true});
  try {
    await openPlayer(page, `${base}index.html`);
    const az0 = (await state(page)).azimuth;
    const box = await (await page.$('#view')).boundingBox();
    must(box && box.width > 50, 'no visible #view canvas');
    const y = box.y + box.height / 2, x0 = box.x + box.width * 0.3, x1 = box.x + box.width * 0.7;
    const touch = await page.touchscreen.touchStart(x0, y);
    for (let i = 1; i <= 10; i++) { await touch.move(x0 + ((x1 - x0) * i) / 10, y); await new Promise((r) => setTimeout(r, 30)); }
    await touch.end();
    await new Promise((r) => setTimeout(r, 300));
    const st = await state(page), az1 = st.azimuth;
    must(Number.isFinite(az0) && Number.isFinite(az1), `no azimuth in the state (${az0}, ${az1})`);
    must(Math.abs(az1 - az0) > 1, `azimuth ${az0} -> ${az1} after a ${Math.round(x1 - x0)} px drag`);
    return `azimuth ${az0} -> ${az1}${st.from ? ` (read from the ${st.from} URL)` : ''}`;
  } finally { await page.done(); }
});

await test('t', 'stereo from the URL, the panel list and V, kept by the view link', async () => {
  const page = await newPage({width: 1280, height: 800});
  try {
    await openPlayer(page, `${base}index.html?stereo=anaglyph&eye_separation=30`);
    const st = await page.evaluate(() => window.boldcast.state());
    must(st.stereo === 'anaglyph' && st.eye_separation === 30, `state stereo ${st.stereo}, eye_separation ${st.eye_separation}`);
    await page.waitForFunction(() => document.getElementById('stereo').value === 'anaglyph', {timeout: 5000})
      .catch(() => { throw new Error('the panel\'s #stereo does not show anaglyph'); });
    await page.select('#stereo', 'top-bottom');
    await page.waitForFunction(() => window.boldcast.state().stereo === 'top-bottom', {timeout: 5000})
      .catch(() => { throw new Error('choosing top-bottom in #stereo did not reach the module'); });
    await page.evaluate(() => document.activeElement?.blur());  // keys to the view, not the list
    await page.keyboard.press('KeyV');  // top-bottom -> anaglyph
    await page.waitForFunction(() => window.boldcast.state().stereo === 'anaglyph', {timeout: 5000})
      .catch(() => { throw new Error('V did not cycle top-bottom to anaglyph'); });
    await page.evaluate(() => document.getElementById('copy-link').click());  // the link goes into the address bar too
    const link = await page.evaluate(() => location.href);
    const q = new URLSearchParams(new URL(link).search);
    must(q.get('stereo') === 'anaglyph' && q.get('eye_separation') === '30', `the view link ${link}`);
    return 'anaglyph from the URL, top-bottom from the list, anaglyph again from V; the link keeps it';
  } finally { await page.done(); }
});

await test('g', 'screenshot of the page at 1280x800 with the demo loaded', async () => {
  const page = await newPage({width: 1280, height: 800});
  try {
    // The README's scene (docs/img/combined.png): the head cut open at x = -40 mm, activity over anatomy.
    await openPlayer(page, `${base}index.html?time=17&azimuth=-60&elevation=15&preset=brain&blend=over&clip=-1,0,0,40`);
    await new Promise((r) => setTimeout(r, 1500));  // let the full-resolution frame follow the first
    fs.mkdirSync(outDir, {recursive: true});
    const file = path.join(outDir, 'page.png');
    await page.screenshot({path: file});
    const im = PNG.sync.read(fs.readFileSync(file));
    must(im.width === 1280 && im.height === 800, `screenshot is ${im.width}x${im.height}`);
    if (flag('--readme-shot')) {
      fs.mkdirSync(path.join(repo, 'docs', 'img'), {recursive: true});
      fs.copyFileSync(file, path.join(repo, 'docs', 'img', 'web-player.png'));
    }
    return file + (flag('--readme-shot') ? ' and docs/img/web-player.png' : '');
  } finally { await page.done(); }
});

await test('h', 'the panel does not cover the canvas at 390x844 and 844x390', async () => {
  const notes = [];
  for (const [w, h] of [[390, 844], [844, 390]]) {
    const page = await newPage({width: w, height: h, isMobile: true, hasTouch: true});
    try {
      await openPlayer(page, `${base}index.html`);
      const r = await page.evaluate((sel) => {
        const rect = (e) => { const b = e.getBoundingClientRect(); return {x: b.left, y: b.top, r: b.right, b: b.bottom, sel: e.id ? `#${e.id}` : e.className}; };
        const view = document.getElementById('view');
        const panel = sel ? document.querySelector(sel)
          : document.querySelector('#panel') || document.querySelector('#controls') || document.querySelector('.panel') || document.querySelector('aside');
        return {view: view && rect(view), panel: panel && rect(panel)};
      }, opt('--panel', ''));
      must(r.view, 'no #view');
      must(r.panel, 'no panel (#panel, #controls, .panel or aside; --panel SELECTOR)');
      const v = r.view, p = r.panel;
      // The part of the canvas inside the window: a panel "beside" a canvas pushed off screen is no pass.
      const vw = Math.min(v.r, w) - Math.max(v.x, 0), vh = Math.min(v.b, h) - Math.max(v.y, 0);
      must(vw >= 100 && vh >= 100, `${w}x${h}: only ${Math.round(vw)}x${Math.round(vh)} px of #view is on screen`);
      const ix = Math.min(v.r, p.r) - Math.max(v.x, p.x), iy = Math.min(v.b, p.b) - Math.max(v.y, p.y);
      must(!(ix > 0.5 && iy > 0.5), `${w}x${h}: ${p.sel} [${p.x},${p.y},${p.r},${p.b}] overlaps #view [${v.x},${v.y},${v.r},${v.b}] by ${ix.toFixed(0)}x${iy.toFixed(0)} px`);
      notes.push(`${w}x${h}: #view ${Math.round(vw)}x${Math.round(vh)} on screen, ${p.sel} apart`);
    } finally { await page.done(); }
  }
  return notes.join('; ');
});

await browser.close();
console.log(`1..${n}`);
if (failed) console.log(`# ${failed} of ${n} failed`);
process.exit(failed ? 1 : 0);
