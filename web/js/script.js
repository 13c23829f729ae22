// Scripted mode (?frames=N): the sequence `boldcast render --frames N --orbit D --time-step K`
// renders, timed by the module, with its statistics (and with &shot=1 the last frame as a PNG)
// written into the page for a test or a bench to read.

import { opaqueOverBlack } from './api.js';
import { pngDataUrl } from './png.js';

const NUMBER = /^[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$/i;
const number = (text) => (NUMBER.test(text.trim()) ? Number(text) : text);  // the module names a bad one
const flag = (text) => !['0', 'false', 'off', 'no'].includes(text.trim().toLowerCase());

// size=W or WxH, 512 square by default.
export function scriptSize(params) {
  const text = params.get('size') ?? '512';
  const m = /^(\d+)(?:x(\d+))?$/i.exec(text.trim());
  if (!m || Number(m[1]) < 1 || (m[2] !== undefined && Number(m[2]) < 1)) {
    throw new Error(`size: expected W or WxH in pixels, got "${text}"`);
  }
  return { width: Number(m[1]), height: Number(m[2] ?? m[1]) };
}

export function scriptParams(params) {
  const script = { frames: number(params.get('frames')), ...scriptSize(params) };
  if (params.has('orbit')) script.orbit = number(params.get('orbit'));
  if (params.has('timestep')) script.timestep = number(params.get('timestep'));
  if (params.has('skip')) script.skip = flag(params.get('skip'));
  if (params.has('ert')) script.ert = flag(params.get('ert'));
  if (params.has('reuse')) script.reuse = flag(params.get('reuse'));
  return script;
}

// The GPU as the browser names it, from a context of its own (the module's canvas is the
// module's). WEBGL_debug_renderer_info gives the unmasked name where the browser allows it.
export function unmaskedRenderer() {
  const canvas = document.createElement('canvas');
  canvas.width = canvas.height = 1;
  const gl = canvas.getContext('webgl2');
  if (!gl) return 'no WebGL2 context';
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const name = info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  gl.getExtension('WEBGL_lose_context')?.loseContext();
  return String(name);
}

// A result element, made when its text is ready so that waiting for the element is waiting
// for the result.
export function putResult(id, text) {
  let el = document.getElementById(id);
  if (!el) {
    el = document.createElement('pre');
    el.id = id;
    el.hidden = true;
    document.body.append(el);
  }
  el.textContent = text;
}

// timing: {open_to_first_frame_ms, page_to_first_frame_ms}
export async function runScript({ api, loader, params, backend, timing }) {
  const script = scriptParams(params);
  const steps = api.scriptSteps(script);
  await loader.ensureSteps(steps);
  api.script(script);
  if (params.get('shot') === '1') {
    api.scriptShot();
    const { width, height, bytes } = api.pixels();
    putResult('boldcast-shot', await pngDataUrl(opaqueOverBlack(bytes), width, height));
  }
  const renderer = backend === 'cpu' ? api.rendererInfo().renderer : unmaskedRenderer();
  // Written last: its presence says the run (and the shot) are done.
  putResult('boldcast-stats', api.scriptStats({ backend, renderer, ...timing }));
}
