// Boot: load the wasm module, open the .bcv (URL or local file), make the renderer (WebGL2, or
// the CPU renderer when WebGL2 fails or ?backend=cpu), then draw from requestAnimationFrame.

const bootStart = performance.now();  // open_to_first_frame_ms counts from here

import { wrapModule, opaqueOverBlack, ModuleError } from './api.js';
import { Loader, LoadError, openUrlSource, openFileSource } from './loader.js';
import { Panel } from './ui.js';
import { attachPointer, attachKeys } from './gestures.js';
import { parseScene, parsePageOptions, viewUrl } from './url.js';
import { runScript, putResult, scriptSize, unmaskedRenderer } from './script.js';
import { encodePng } from './png.js';

const params = new URLSearchParams(location.search);
const stage = document.getElementById('stage');
const busy = document.getElementById('busy');
const busyText = document.getElementById('busy-text');
const busyBar = document.getElementById('busy-bar');
const buffering = document.getElementById('buffering');
const messageLine = document.getElementById('message');

let options;            // parsePageOptions(params)
let wasm = null;        // wrapModule(the module)
let session = null;     // the open file: {loader, abort, backend, canvas, ctx2d, fileUrl, ...}
let firstFrameAt = 0;   // performance.now() of the first frame drawn, for the stats
let moduleFile = '';    // which build runs: boldcast.js or boldcast-mt.js
let moduleNote = '';    // why the threaded build is not the one running, when it should be

// ---- messages --------------------------------------------------------------------------

function showBusy(text, fraction) {
  busy.hidden = false;
  busyText.textContent = text;
  if (fraction === undefined) busyBar.removeAttribute('value');
  else busyBar.value = fraction;
}

function hideBusy() {
  busy.hidden = true;
}

// One visible line; fatal ones stop the file's loop (the last frame stays on the canvas).
function showError(text, { fatal = true } = {}) {
  let el = document.getElementById('boldcast-error');
  if (!el) {
    el = document.createElement('p');
    el.id = 'boldcast-error';
    el.className = 'error';
    el.setAttribute('role', 'alert');
    stage.append(el);
  }
  el.textContent = text;
  hideBusy();
  buffering.hidden = true;
  if (fatal && session) stopSession(session);
  if (options?.scripted && fatal) putResult('boldcast-stats', JSON.stringify({ error: text }));
  console.error(text);
}

function clearError() {
  document.getElementById('boldcast-error')?.remove();
}

let noticeTimer = 0;
function notice(text) {
  messageLine.textContent = text;
  messageLine.hidden = false;
  clearTimeout(noticeTimer);
  noticeTimer = setTimeout(() => { messageLine.hidden = true; }, 4000);
}

const roundMs = (ms) => Math.round(ms * 10) / 10;

const errorText = (e) => (e instanceof ModuleError || e instanceof LoadError ? e.message : String(e.message || e));

// ---- the module ------------------------------------------------------------------------

async function importModule(file) {
  let factory;
  try {
    factory = (await import(`../${file}`)).default;
  } catch (e) {
    throw new Error(`${file}: could not load the player module (${e.message})`);
  }
  const M = await factory({
    print: (text) => console.log(text),
    printErr: (text) => console.warn(text),
  });
  moduleFile = file;
  return wrapModule(M);
}

// The pthreads build needs SharedArrayBuffer, which only a cross-origin-isolated page has;
// when it cannot start, the single-threaded build still can.
async function loadModule() {
  if (self.crossOriginIsolated) {
    try {
      return await importModule('boldcast-mt.js');
    } catch (e) {
      moduleNote = ` (the threaded build failed: ${e.message})`;
      console.warn(e.message);
    }
  }
  return importModule('boldcast.js');
}

// ---- canvas and backends ---------------------------------------------------------------

// A fresh <canvas id="view">: a canvas that had a WebGL context cannot give a 2D one.
function freshCanvas() {
  const old = document.getElementById('view');
  const canvas = document.createElement('canvas');
  canvas.id = 'view';
  old.replaceWith(canvas);
  return canvas;
}

function createRenderer(s) {
  let reason = null;
  if (options.backend === 'webgl2') {
    s.canvas = freshCanvas();
    try {
      wasm.rendererCreate(0, '#view');
      s.backend = 'webgl2';
      s.canvas.addEventListener('webglcontextlost', (e) => {
        e.preventDefault();
        showError('WebGL: the context was lost (the GPU was reset or the page used too much GPU memory); reload the page');
      });
      return;
    } catch (e) {
      reason = errorText(e);
    }
  }
  s.canvas = freshCanvas();
  wasm.rendererCreate(1, '#view');
  s.backend = 'cpu';
  s.ctx2d = s.canvas.getContext('2d');
  s.scratch = document.createElement('canvas');
  s.fallbackReason = reason;
}

function describeBackend(s) {
  const info = wasm.rendererInfo();
  // WebGL's own renderer string is masked ("WebKit WebGL"); the debug extension names the GPU.
  let text = info.backend === 'webgl2' ? `WebGL2: ${unmaskedRenderer()}` : `CPU: ${info.renderer}`;
  if (s.fallbackReason) text += ` (fell back from WebGL2: ${s.fallbackReason})`;
  else if (s.backend === 'cpu') text += ' (asked for with backend=cpu)';
  text += moduleFile === 'boldcast-mt.js' ? ' · threaded module' : ` · single-threaded module${moduleNote}`;
  return text;
}

// Drawing buffer = CSS size x devicePixelRatio; scripted runs use their fixed size. The
// module sizes a WebGL canvas' buffer itself (smaller while the view moves; the CSS stretches
// it); the page sizes the CPU backend's 2D canvas.
function sizeCanvas(s) {
  let width, height;
  if (options.scripted) {
    ({ width, height } = scriptSize(params));
    s.canvas.style.width = `${width / devicePixelRatio}px`;
    s.canvas.style.height = `${height / devicePixelRatio}px`;
  } else {
    const r = stage.getBoundingClientRect();
    width = Math.max(1, Math.round(r.width * devicePixelRatio));
    height = Math.max(1, Math.round(r.height * devicePixelRatio));
  }
  if (s.bufferWidth === width && s.bufferHeight === height) return;
  s.bufferWidth = width;
  s.bufferHeight = height;
  if (s.backend === 'cpu') {
    s.canvas.width = width;
    s.canvas.height = height;
  }
  wasm.resize(width, height);
}

// The CPU renderer's frame, over black, stretched to the canvas.
function drawCpuFrame(s) {
  const { width, height, bytes } = wasm.pixels();
  if (!width || !height) return;
  const image = new ImageData(opaqueOverBlack(bytes), width, height);
  if (width === s.canvas.width && height === s.canvas.height) {
    s.ctx2d.putImageData(image, 0, 0);
    return;
  }
  if (s.scratch.width !== width || s.scratch.height !== height) {
    s.scratch.width = width;
    s.scratch.height = height;
  }
  s.scratch.getContext('2d').putImageData(image, 0, 0);
  s.ctx2d.imageSmoothingEnabled = true;
  s.ctx2d.drawImage(s.scratch, 0, 0, s.canvas.width, s.canvas.height);
}

// ---- the frame loop --------------------------------------------------------------------

function tick(s) {
  if (s.stopped) return;
  try {
    drawFrame(s);
  } catch (e) {
    showError(errorText(e));  // a module error, or a trap inside the module
    return;
  }
  if (!s.stopped && !s.scriptDone) s.raf = requestAnimationFrame(() => tick(s));
}

// The annotations over the volume, from the module's layout (the same as the desktop
// player's and boldcast render --annotate's), redrawn when it changes.
const annotationCanvas = document.getElementById('annotations');
let annotationsDrawn = '';
function drawAnnotations() {
  const text = wasm.annotations();
  if (text === annotationsDrawn) return;
  annotationsDrawn = text;
  const a = JSON.parse(text);
  if (annotationCanvas.width !== a.width || annotationCanvas.height !== a.height) {
    annotationCanvas.width = a.width;
    annotationCanvas.height = a.height;
  }
  const ctx = annotationCanvas.getContext('2d');
  ctx.clearRect(0, 0, a.width, a.height);
  const css = (c) => `rgba(${c[0]}, ${c[1]}, ${c[2]}, ${c[3]})`;
  for (const [x, y, w, h, r, g, b, alpha] of a.fills) {
    ctx.fillStyle = css([r, g, b, alpha]);
    ctx.fillRect(x, y, w, h);
  }
  for (const t of a.texts) {
    ctx.font = `${t.size}px "DejaVu Sans", sans-serif`;
    ctx.textAlign = t.align_x;
    ctx.textBaseline = t.align_y;
    if (t.shadow[3] > 0) {
      ctx.fillStyle = css(t.shadow);
      ctx.fillText(t.text, t.x + 1, t.y + 1);
    }
    ctx.fillStyle = css(t.rgba);
    ctx.fillText(t.text, t.x, t.y);
  }
}

function drawFrame(s) {
  const rc = wasm.frame();
  const now = performance.now();
  // 2 may follow a drawn frame too (playback holding at the last step it has)
  if (s.backend === 'cpu' && rc !== 0) drawCpuFrame(s);
  if (rc === 1 && !options.scripted) drawAnnotations();
  if (rc === 1) {
    panel.frameDrawn(now / 1000);
    if (!s.firstFrame) {
      s.firstFrame = true;
      if (!firstFrameAt) firstFrameAt = now;
      hideBusy();
      s.onFirstFrame?.();
    }
  }
  const wanted = wasm.wantedStep();
  if (rc === 2) {
    const text = `buffering step ${wanted}`;
    if (buffering.textContent !== text) buffering.textContent = text;
    buffering.hidden = false;
    s.loader.ensureStep(wanted).catch(() => {});  // a failure shows through loader.failure
  } else {
    buffering.hidden = true;
  }
  if (!options.scripted) s.loader.pump(wanted);
  if (s.loader.failure) throw s.loader.failure;
  panel.update(wasm.get(), now / 1000);
}

function stopSession(s) {
  s.stopped = true;
  panel.setReady(false);
  cancelAnimationFrame(s.raf);
  s.abort.abort();
  s.loader?.close();
  s.resizeObserver?.disconnect();
  if (s.onWindowResize) window.removeEventListener('resize', s.onWindowResize);
}

// ---- opening a file --------------------------------------------------------------------

// The scene a later file starts with: the view of the one before (if one was shown).
function carriedScene() {
  if (!session?.backend) return {};
  const last = wasm.get();
  const scene = {};
  for (const key of ['azimuth', 'elevation', 'zoom', 'preset', 'lut', 'skip', 'ert', 'reuse', 'blend']) {
    if (last[key] !== undefined) scene[key] = last[key];
  }
  return scene;
}

// openSource({onBytes, signal}) -> a source (loader.js); label names it in the progress.
async function openFile(openSource, label, fileUrl, scene) {
  if (session) stopSession(session);
  clearError();
  const s = { abort: new AbortController(), fileUrl, stopped: false };
  session = s;
  showBusy(`opening ${label}…`);
  try {
    s.loader = new Loader(wasm, null, {
      budgetBytes: options.budgetBytes,
      onProgress: (p) => {
        panel.setProgress(p);
        if (!s.firstFrame) showBusy(`loading ${label}: ${(p.bytes / 1048576).toFixed(1)} MB`,
          p.size ? Math.min(1, p.bytes / Math.min(p.size, s.firstBytes || p.size)) : undefined);
      },
    });
    s.loader.source = await openSource({ onBytes: (n) => s.loader.countBytes(n), signal: s.abort.signal });
    const info = await s.loader.open();
    if (s.stopped) return;
    // What the first frame needs: the static sections and one step.
    s.firstBytes = s.loader.bytesLoaded + s.loader.staticBytes + info.step_bytes;
    panel.setFile(info, fileUrl);
    await s.loader.loadStatic();
    const time = Number.isInteger(scene.reset.time) && scene.reset.time >= 0 && scene.reset.time < info.timesteps
      ? scene.reset.time : 0;
    await s.loader.ensureStep(time);
    if (s.stopped) return;
    createRenderer(s);
    try {
      wasm.stateReset(scene.reset);
      if (Object.keys(scene.set).length) wasm.set(scene.set);
    } catch (e) {
      if (options.scripted) throw e;
      // A bad value in the link: say which, and show the file with the default view.
      showError(errorText(e), { fatal: false });
      wasm.stateReset({});
    }
    panel.setBackend(describeBackend(s));
    panel.setReady(true);
    panel.setHelp(wasm.keyBindings());
    sizeCanvas(s);
    if (!options.scripted) {
      s.resizeObserver = new ResizeObserver(() => sizeCanvas(s));
      s.resizeObserver.observe(stage);
      // A browser zoom changes devicePixelRatio without resizing the stage.
      s.onWindowResize = () => sizeCanvas(s);
      window.addEventListener('resize', s.onWindowResize);
    }
    showBusy('drawing the first frame…');
    const firstFrame = new Promise((resolve) => { s.onFirstFrame = resolve; });
    s.raf = requestAnimationFrame(() => tick(s));
    if (options.scripted) {
      await firstFrame;
      s.scriptDone = true;  // the script draws the rest itself
      await runScript({
        api: wasm, loader: s.loader, params, backend: s.backend,
        timing: {
          open_to_first_frame_ms: roundMs(firstFrameAt - bootStart),
          page_to_first_frame_ms: roundMs(firstFrameAt),  // performance.now() counts from navigation start
        },
      });
    }
  } catch (e) {
    // A file replaced by another, or stopped by an error already shown, says nothing more.
    if (session === s && !s.abort.signal.aborted) showError(errorText(e));
  }
}

// early: a source already being opened (boot starts it while the module loads).
function openUrl(url, scene, early = null) {
  return openFile((opts) => early ? early(opts) : openUrlSource(url, opts), url, url, scene);
}

function openLocalFile(file) {
  const scene = { reset: wasm ? carriedScene() : {}, set: {} };
  return openFile(async (opts) => openFileSource(file, opts), file.name, null, scene);
}

// ---- panel actions ---------------------------------------------------------------------

const live = () => (session && !session.stopped && session.backend ? wasm : null);

function setState(values) {
  if (!live()) return;
  try {
    wasm.set(values);
  } catch (e) {
    showError(errorText(e), { fatal: false });
  }
}

// The view as it is, at the full size of the canvas: a one-frame script of the current
// scene, read back by bc_script_shot.
async function saveImage() {
  if (!live()) return;
  try {
    wasm.script({ frames: 1, width: session.bufferWidth, height: session.bufferHeight });
    wasm.scriptShot();
    const { width, height, bytes } = wasm.pixels();
    const png = await encodePng(opaqueOverBlack(bytes), width, height);
    const state = wasm.get();
    const link = document.createElement('a');
    link.href = URL.createObjectURL(new Blob([png], { type: 'image/png' }));
    link.download = `boldcast-step${state.time}-az${Math.round(state.azimuth)}.png`;
    link.click();
    setTimeout(() => URL.revokeObjectURL(link.href), 10000);
    notice(`saved ${link.download}`);
  } catch (e) {
    showError(errorText(e), { fatal: false });
  }
}

async function copyLink() {
  if (!live()) return;
  const url = viewUrl(wasm.get(), { fileUrl: session.fileUrl, params });
  history.replaceState(null, '', url);
  try {
    await navigator.clipboard.writeText(url);
    notice(session.fileUrl ? 'link copied' : 'link copied (a local file cannot be linked: open it by URL to share it)');
  } catch {
    panel.showLink(url);  // no clipboard (an insecure origin, or refused): the user copies it
  }
}

async function loadLut(file) {
  if (!live()) return;
  try {
    wasm.lutLoad(file.name, new Uint8Array(await file.arrayBuffer()));
  } catch (e) {
    showError(errorText(e), { fatal: false });
  }
}

const panel = new Panel({
  set: setState,
  key: (index) => live()?.key(index, false, false),
  openUrl: (url) => wasm && openUrl(url, { reset: carriedScene(), set: {} }),
  openFile: (file) => wasm && openLocalFile(file),
  loadLut,
  copyLink,
  saveImage,
});

// ---- input -----------------------------------------------------------------------------

attachPointer(stage, live);
attachKeys(live, (code) => {
  if (code === 'Escape' && wasm.get().help) {
    wasm.set({ help: false });
    return true;
  }
  if (code === 'KeyS') {
    saveImage();
    return true;
  }
  return false;
});
document.getElementById('help').addEventListener('click', () => live()?.key(20, false, false));

// Drag and drop a .bcv anywhere on the page.
const dropHint = document.getElementById('drop-hint');
document.addEventListener('dragover', (e) => {
  if (![...e.dataTransfer.types].includes('Files')) return;
  e.preventDefault();
  dropHint.hidden = false;
});
document.addEventListener('dragleave', (e) => { if (!e.relatedTarget) dropHint.hidden = true; });
document.addEventListener('drop', (e) => {
  e.preventDefault();
  dropHint.hidden = true;
  const file = e.dataTransfer.files[0];
  if (file && wasm) openLocalFile(file);
});

// ---- boot ------------------------------------------------------------------------------

// In scripted mode nothing may leave a test waiting: an uncaught error becomes the result.
function failScript(text) {
  if (options?.scripted && !document.getElementById('boldcast-stats')) showError(text);
}
window.addEventListener('error', (e) => failScript(e.message || String(e.error)));
window.addEventListener('unhandledrejection', (e) => failScript(errorText(e.reason ?? 'unhandled rejection')));

async function boot() {
  try {
    options = parsePageOptions(params);
    document.body.classList.toggle('scripted', options.scripted);
    if (options.scripted) scriptSize(params);  // a bad size fails before any download
    const scene = parseScene(params);
    showBusy('loading the player…');
    // The file's first requests go out while the module downloads and compiles.
    const early = new AbortController();
    const sourcing = openUrlSource(options.file, {
      onBytes: (n) => session?.loader?.countBytes(n),
      signal: early.signal,
    });
    sourcing.catch(() => {});  // reported by openFile, which awaits it
    wasm = await loadModule();
    await openUrl(options.file, scene, (opts) => {
      opts.signal.addEventListener('abort', () => early.abort());
      return sourcing;
    });
  } catch (e) {
    options ??= { scripted: params.has('frames') };
    showError(errorText(e));
  }
}

// The player's state for scripts and tests (the module's bc_get()), or null before a file shows.
window.boldcast = { state: () => live()?.get() ?? null };

boot();
