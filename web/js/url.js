// The view in the page's URL: parsed at boot into the scene bc_state_reset takes (numbers as
// numbers, switches as booleans), and written back from bc_get() for "copy link".
//
//   file=URL (default demo.bcv beside the page)   budget=MB (512)   backend=webgl2|cpu
//   time=STEP azimuth=DEG elevation=DEG zoom=X mode=NAME threshold=V or POS,NEG
//   (or threshold_pos / threshold_neg) preset=NAME lut=NAME skip=0|1 ert=0|1 reuse=0|1 blend=NAME
//   clip=NX,NY,NZ,D cut=0|1 cut_depth=MM activity_opacity=X step=VOXELS ortho=0|1 rate=STEPS_PER_S
//   stereo=off|sbs|top-bottom|anaglyph eye_separation=MM
//   scripted mode (script.js): frames=N orbit=DEG timestep=K size=W|WxH shot=1

const NUMBER_KEYS = ['time', 'azimuth', 'elevation', 'zoom', 'threshold', 'threshold_pos', 'threshold_neg',
  'activity_opacity', 'step', 'cut_depth', 'rate', 'eye_separation'];
const BOOLEAN_KEYS = ['skip', 'ert', 'reuse', 'cut', 'ortho'];
const STRING_KEYS = ['mode', 'preset', 'lut', 'blend', 'clip', 'stereo'];
// bc_state_reset takes the scene; these few only bc_set takes, so they go to it after the reset.
const SET_ONLY_KEYS = ['activity_opacity', 'cut_depth', 'rate'];

const NUMBER = /^[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$/i;

// A value the page cannot read as its type goes to the module as the text it is, so the
// module's error names the parameter and shows the value.
function parseNumber(text) {
  return NUMBER.test(text.trim()) ? Number(text) : text;
}

function parseBoolean(text) {
  const t = text.trim().toLowerCase();
  if (['1', 'true', 'on', 'yes'].includes(t)) return true;
  if (['0', 'false', 'off', 'no'].includes(t)) return false;
  return text;
}

// Returns {reset, set}: the JSON for bc_state_reset and for a bc_set after it.
export function parseScene(params) {
  const scene = {};
  for (const key of NUMBER_KEYS) {
    if (!params.has(key)) continue;
    const text = params.get(key);
    // threshold=POS,NEG (as on the desktop's command line) goes as text: the module reads it
    scene[key] = key === 'threshold' && text.includes(',') ? text : parseNumber(text);
  }
  for (const key of BOOLEAN_KEYS) if (params.has(key)) scene[key] = parseBoolean(params.get(key));
  for (const key of STRING_KEYS) if (params.has(key)) scene[key] = params.get(key);
  const reset = {}, set = {};
  for (const [key, value] of Object.entries(scene)) (SET_ONLY_KEYS.includes(key) ? set : reset)[key] = value;
  return { reset, set };
}

// The page's own options (not part of the scene).
export function parsePageOptions(params) {
  const budget = params.has('budget') ? parseNumber(params.get('budget')) : 512;
  if (typeof budget !== 'number' || !(budget > 0)) {
    throw new Error(`budget: expected a positive number of MB, got "${params.get('budget')}"`);
  }
  const backend = params.get('backend') || 'webgl2';
  if (!['webgl2', 'webgl', 'gl', 'cpu'].includes(backend)) {
    throw new Error(`backend: expected webgl2 or cpu, got "${backend}"`);
  }
  return {
    file: params.get('file') || 'demo.bcv',
    backend: backend === 'cpu' ? 'cpu' : 'webgl2',
    budgetBytes: budget * 1024 * 1024,
    scripted: params.has('frames'),
  };
}

const round = (value, digits) => Number(value.toFixed(digits));

// The current view as a link. The file is kept only when it came from a URL (a local file
// cannot be linked); backend and budget are kept as the page was asked for them.
export function viewUrl(state, { fileUrl, params }) {
  const out = new URLSearchParams();
  if (fileUrl) out.set('file', fileUrl);
  out.set('time', String(state.time));
  out.set('azimuth', String(round(state.azimuth, 1)));
  out.set('elevation', String(round(state.elevation, 1)));
  out.set('zoom', String(round(state.zoom, 3)));
  out.set('mode', state.mode);
  const pos = round(state.threshold_pos, 4), neg = round(state.threshold_neg, 4);
  out.set('threshold', pos === neg ? String(pos) : `${pos},${neg}`);
  out.set('preset', state.preset);
  out.set('lut', state.lut);
  if (state.blend) out.set('blend', state.blend);
  if (state.ortho) out.set('ortho', '1');
  if (state.activity_opacity !== undefined && state.activity_opacity !== 1) {
    out.set('activity_opacity', String(round(state.activity_opacity, 3)));
  }
  out.set('skip', state.skip ? '1' : '0');
  out.set('ert', state.ert ? '1' : '0');
  if (state.reuse === false) out.set('reuse', '0');
  if (state.cut) {
    out.set('cut', '1');
    out.set('cut_depth', String(round(state.cut_depth, 1)));
  }
  if (state.stereo && state.stereo !== 'off') {
    out.set('stereo', state.stereo);
    out.set('eye_separation', String(round(state.eye_separation, 1)));
  }
  for (const key of ['backend', 'budget']) if (params.has(key)) out.set(key, params.get(key));
  const url = new URL(location.href);
  url.search = out.toString().replace(/%2C/gi, ',');  // POS,NEG and clip planes stay readable
  return url.toString();
}
