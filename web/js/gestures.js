// Pointer, touch, wheel and keys on the view, translated into the module's input calls.
// Mouse: left drag orbits, right (or middle) drag pans, the wheel zooms. Touch: one finger
// orbits, two fingers pan (at their midpoint) and pinch to zoom.

// KeyboardEvent.code -> the module's key index (the contract's table).
export const KEY_INDEX = {
  Space: 0, ArrowLeft: 1, ArrowRight: 2, ArrowUp: 3, ArrowDown: 4, Home: 5, End: 6, Tab: 7, Escape: 8,
  F12: 9, BracketLeft: 10, BracketRight: 11, Comma: 12, Period: 13, Equal: 14, NumpadAdd: 14, Minus: 15,
  NumpadSubtract: 15, KeyA: 16, KeyB: 17, KeyC: 18, KeyE: 19, KeyH: 20, KeyK: 21, KeyL: 22, KeyM: 23,
  KeyO: 24, KeyP: 25, KeyQ: 26, KeyR: 27, KeyS: 28, KeyT: 29, KeyW: 30, KeyX: 31, KeyI: 32, KeyV: 33, KeyU: 34,
};

// Keys the page handles itself rather than the module: Tab moves the focus (the panel has
// its own collapse button), Q and Escape would quit a desktop window, a browser keeps F12,
// and S saves the frame as a download.
const PAGE_KEYS = new Set(['Tab', 'KeyQ', 'Escape', 'F12', 'KeyS']);

const MOUSE_BUTTON = { 0: 0, 1: 2, 2: 1 };  // DOM button -> module button (0 orbit, 1 pan, 2 middle)

const distance = (a, b) => Math.hypot(a.x - b.x, a.y - b.y);
const midpoint = (a, b) => ({ x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 });

// getApi() returns the module wrapper, or null while no file is open.
export function attachPointer(stage, getApi) {
  const touches = new Map();  // pointerId -> {x, y} for touch and pen
  let mouseButton = -1;
  let pinch = 0;

  const local = (e) => {
    const r = stage.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top, h: r.height };
  };

  // Re-press for the current number of fingers: one orbits, two pan and pinch.
  const pressTouches = (api, h) => {
    const points = [...touches.values()];
    if (points.length === 1) {
      api.press(0, points[0].x, points[0].y);
    } else if (points.length >= 2) {
      const m = midpoint(points[0], points[1]);
      api.press(1, m.x, m.y);
      pinch = distance(points[0], points[1]);
      api.move(m.x, m.y, h);
    }
  };

  const releaseTouches = (api) => {
    if (touches.size === 1) api.release(0);
    else if (touches.size >= 2) api.release(1);
  };

  stage.addEventListener('pointerdown', (e) => {
    const api = getApi();
    if (!api || e.target.closest('[data-no-gestures]')) return;
    const p = local(e);
    stage.setPointerCapture(e.pointerId);
    stage.focus({ preventScroll: true });
    if (e.pointerType === 'mouse') {
      if (mouseButton >= 0 || !(e.button in MOUSE_BUTTON)) return;
      mouseButton = MOUSE_BUTTON[e.button];
      api.press(mouseButton, p.x, p.y);
      api.move(p.x, p.y, p.h);
    } else {
      if (touches.size >= 2) return;  // a third finger is ignored
      releaseTouches(api);
      touches.set(e.pointerId, p);
      pressTouches(api, p.h);
    }
    e.preventDefault();
  });

  stage.addEventListener('pointermove', (e) => {
    const api = getApi();
    if (!api) return;
    const p = local(e);
    if (e.pointerType === 'mouse') {
      if (mouseButton >= 0) api.move(p.x, p.y, p.h);
      return;
    }
    if (!touches.has(e.pointerId)) return;
    touches.set(e.pointerId, p);
    const points = [...touches.values()];
    if (points.length === 1) {
      api.move(p.x, p.y, p.h);
    } else {
      const m = midpoint(points[0], points[1]);
      api.move(m.x, m.y, p.h);
      const d = distance(points[0], points[1]);
      if (pinch > 0 && d > 0) api.zoomBy(d / pinch);
      pinch = d;
    }
  });

  const end = (e) => {
    const api = getApi();
    if (!api) return;
    if (e.pointerType === 'mouse') {
      // pointerup for another button than the dragging one leaves the drag going
      const other = e.type === 'pointerup' && MOUSE_BUTTON[e.button] !== mouseButton;
      if (mouseButton >= 0 && !other) {
        api.release(mouseButton);
        mouseButton = -1;
      }
      return;
    }
    if (!touches.has(e.pointerId)) return;
    releaseTouches(api);
    touches.delete(e.pointerId);
    pressTouches(api, local(e).h);
  };
  stage.addEventListener('pointerup', end);
  stage.addEventListener('pointercancel', end);
  stage.addEventListener('lostpointercapture', end);
  stage.addEventListener('contextmenu', (e) => e.preventDefault());

  stage.addEventListener('wheel', (e) => {
    const api = getApi();
    if (!api) return;
    e.preventDefault();
    // One notch: 100 pixels, 3 lines or a page; up (negative deltaY) zooms in.
    const perNotch = e.deltaMode === 1 ? 3 : e.deltaMode === 2 ? 1 : 100;
    const notches = -e.deltaY / perNotch;
    if (notches) api.scroll(notches);
  }, { passive: false });
}

// Whether the focused control would use this key itself (typing, a slider's arrows, a
// button's Space); then the module does not get it.
function controlWantsKey(target, code) {
  if (!(target instanceof Element)) return false;
  if (target.isContentEditable || target.tagName === 'TEXTAREA') return true;
  if (target.tagName === 'SELECT') return true;
  if (target.tagName === 'INPUT') {
    const type = target.type;
    if (type === 'range') return /^(Arrow|Home|End|Page)/.test(code);
    if (type === 'checkbox' || type === 'radio' || type === 'button' || type === 'file') {
      return code === 'Space' || code === 'Enter';
    }
    return true;  // text, url, number: typing
  }
  if (target.tagName === 'BUTTON') return code === 'Space' || code === 'Enter';
  return false;
}

// onPageKey(code, event) handles the keys the page keeps; it returns true when it acted.
export function attachKeys(getApi, onPageKey) {
  window.addEventListener('keydown', (e) => {
    const api = getApi();
    if (!api || e.ctrlKey || e.metaKey || e.altKey) return;
    if (controlWantsKey(e.target, e.code)) return;
    if (PAGE_KEYS.has(e.code)) {
      if (onPageKey(e.code, e)) e.preventDefault();
      return;
    }
    const index = KEY_INDEX[e.code];
    if (index === undefined) return;
    e.preventDefault();  // Space and the arrows would scroll the page
    api.key(index, e.shiftKey, e.repeat);
  });
}
