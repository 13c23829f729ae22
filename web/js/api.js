// Typed wrappers over the wasm module's C exports (the contract in the project's web API notes).
// Every call that can fail throws an Error carrying bc_error()'s one-line message.

export class ModuleError extends Error {}

export function wrapModule(M) {
  const fn = (name, ret, args) => M.cwrap(name, ret, args);
  const raw = {
    error: fn('bc_error', 'string', []),
    fileBegin: fn('bc_file_begin', 'number', ['number', 'string']),
    fileSupply: fn('bc_file_supply', 'number', ['number', 'number', 'number']),
    fileOpen: fn('bc_file_open', 'number', []),
    needOffset: fn('bc_need_offset', 'number', []),
    needSize: fn('bc_need_size', 'number', []),
    fileJson: fn('bc_file_json', 'string', []),
    stepRanges: fn('bc_step_ranges', 'string', ['number']),
    stepResident: fn('bc_step_resident', 'number', ['number']),
    evictStep: fn('bc_evict_step', 'number', ['number']),
    residentBytes: fn('bc_resident_bytes', 'number', []),
    rendererCreate: fn('bc_renderer_create', 'number', ['number', 'string']),
    rendererJson: fn('bc_renderer_json', 'string', []),
    stateReset: fn('bc_state_reset', 'number', ['string', 'number']),
    set: fn('bc_set', 'number', ['string', 'number']),
    get: fn('bc_get', 'string', []),
    key: fn('bc_key', 'number', ['number', 'number', 'number', 'number']),
    keyBindings: fn('bc_key_bindings', 'string', []),
    press: fn('bc_press', null, ['number', 'number', 'number']),
    release: fn('bc_release', null, ['number']),
    move: fn('bc_move', null, ['number', 'number', 'number', 'number']),
    zoomBy: fn('bc_zoom_by', null, ['number', 'number']),
    scroll: fn('bc_scroll', null, ['number', 'number']),
    resize: fn('bc_resize', null, ['number', 'number', 'number']),
    frame: fn('bc_frame', 'number', ['number']),
    wantedStep: fn('bc_wanted_step', 'number', []),
    pixels: fn('bc_pixels', 'number', []),
    pixelsWidth: fn('bc_pixels_width', 'number', []),
    pixelsHeight: fn('bc_pixels_height', 'number', []),
    lutLoad: fn('bc_lut_load', 'number', ['string', 'number', 'number']),
    script: fn('bc_script', 'number', ['string']),
    scriptSteps: fn('bc_script_steps', 'string', ['string']),
    scriptStats: fn('bc_script_stats', 'string', ['string']),
    scriptShot: fn('bc_script_shot', 'number', []),
    annotations: fn('bc_annotations', 'string', []),
  };

  const check = (rc) => {
    if (rc === -1) throw new ModuleError(raw.error() || 'the module reported an error without a message');
    return rc;
  };

  // Copies bytes into the module's heap for one call. HEAPU8 is read after _malloc because a
  // growing heap replaces the buffer.
  const withHeapBytes = (bytes, use) => {
    const ptr = M._malloc(Math.max(1, bytes.length));
    try {
      M.HEAPU8.set(bytes, ptr);
      return use(ptr);
    } finally {
      M._free(ptr);
    }
  };

  const now = () => performance.now();  // the module takes the page's clock in ms

  return {
    error: () => raw.error(),
    fileBegin: (size, name) => check(raw.fileBegin(size, name)),
    supply: (offset, bytes) => withHeapBytes(bytes, (ptr) => check(raw.fileSupply(offset, ptr, bytes.length))),
    fileOpen: () => check(raw.fileOpen()),
    need: () => ({ offset: raw.needOffset(), size: raw.needSize() }),
    fileInfo: () => JSON.parse(raw.fileJson()),
    stepRanges: (t) => JSON.parse(raw.stepRanges(t)),
    stepResident: (t) => raw.stepResident(t) === 1,
    // false when the module keeps the step (the one on screen, or the one last drawn)
    evictStep: (t) => check(raw.evictStep(t)) === 1,
    residentBytes: () => raw.residentBytes(),
    rendererCreate: (backend, selector) => check(raw.rendererCreate(backend, selector)),
    rendererInfo: () => JSON.parse(raw.rendererJson()),
    stateReset: (scene) => check(raw.stateReset(JSON.stringify(scene), now())),
    set: (values) => check(raw.set(JSON.stringify(values), now())),
    get: () => JSON.parse(raw.get()),
    key: (index, shift, repeat) => raw.key(index, shift ? 1 : 0, repeat ? 1 : 0, now()) === 1,
    keyBindings: () => JSON.parse(raw.keyBindings()),
    press: (button, x, y) => raw.press(button, x, y),
    release: (button) => raw.release(button),
    move: (x, y, viewHeight) => raw.move(x, y, Math.round(viewHeight), now()),
    zoomBy: (factor) => raw.zoomBy(factor, now()),
    scroll: (notches) => raw.scroll(notches, now()),
    resize: (width, height) => raw.resize(width, height, now()),
    frame: () => check(raw.frame(now())),
    wantedStep: () => raw.wantedStep(),
    // A copy of the last frame's pixels (the heap view would not survive growth, and a
    // SharedArrayBuffer view cannot back an ImageData).
    pixels: () => {
      const width = raw.pixelsWidth(), height = raw.pixelsHeight();
      const ptr = raw.pixels();
      const bytes = new Uint8ClampedArray(width * height * 4);
      if (ptr && width > 0 && height > 0) bytes.set(M.HEAPU8.subarray(ptr, ptr + bytes.length));
      return { width, height, bytes };
    },
    lutLoad: (name, bytes) => withHeapBytes(bytes, (ptr) => check(raw.lutLoad(name, ptr, bytes.length))),
    script: (params) => check(raw.script(JSON.stringify(params))),
    scriptSteps: (params) => {
      const text = raw.scriptSteps(JSON.stringify(params));
      if (!text) throw new ModuleError(raw.error());
      return JSON.parse(text);
    },
    scriptStats: (extra) => raw.scriptStats(JSON.stringify(extra)),
    scriptShot: () => check(raw.scriptShot()),
    // The annotations' primitives at the drawing buffer's size (bc_annotations), as text: the
    // page redraws them only when they change.
    annotations: () => {
      const text = raw.annotations();
      if (!text) throw new ModuleError(raw.error());
      return text;
    },
  };
}

// The frame as the user sees it: the volume composited over black. The module's colour is
// premultiplied, so over black the RGB stays as it is and only alpha becomes opaque.
export function opaqueOverBlack(bytes) {
  for (let i = 3; i < bytes.length; i += 4) bytes[i] = 255;
  return bytes;
}
