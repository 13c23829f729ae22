// The panel: every control writes through bc_set / bc_key, and update() shows bc_get()'s
// state after each frame, so keys and panel never disagree.

const $ = (id) => document.getElementById(id);

const fmt = (value, digits = 3) => (Number.isFinite(value) ? Number(value.toPrecision(digits)).toString() : '–');

function fillSelect(select, names) {
  select.replaceChildren(...names.map((name) => new Option(name, name)));
}

// Sets a control's value unless the user is holding it (a slider being dragged).
function show(control, value) {
  if (document.activeElement === control && control.dataset.held === '1') return;
  if (control.type === 'checkbox') control.checked = Boolean(value);
  else if (String(control.value) !== String(value)) control.value = value;
}

export const LUT_FILE_OPTION = 'load .lut file…';

export class Panel {
  // actions: {set(values), key(index), openUrl(url), openFile(file), loadLut(file), copyLink(), saveImage()}
  constructor(actions) {
    this.actions = actions;
    this.el = {};
    for (const id of ['panel', 'collapse', 'help-button', 'readout', 'backend', 'progress-text', 'progress-bar',
      'play', 'time-text', 'time', 'thr-pos', 'thr-neg', 'thr-pos-value', 'thr-neg-value', 'mode', 'preset', 'lut',
      'lut-file', 'skip', 'ert', 'reuse', 'cut', 'cut-depth', 'cut-depth-value', 'stereo', 'eye-sep', 'eye-sep-value', 'url-form', 'url', 'file', 'save',
      'copy-link', 'link-text', 'help', 'help-table']) this.el[id] = $(id);
    this.frameTimes = [];
    this.lastState = null;
    this.wire();
    this.setReady(false);
  }

  // Until a file is open only the file controls work.
  setReady(ready) {
    const keep = new Set([this.el.url, this.el.file, this.el['url-form'].querySelector('button')]);
    for (const control of this.el.panel.querySelectorAll('input, select, button')) {
      if (!keep.has(control)) control.disabled = !ready;
    }
    if (ready) this.el['cut-depth'].disabled = !(this.lastState && this.lastState.cut);
    if (ready) this.el['eye-sep'].disabled = !(this.lastState && this.lastState.stereo !== 'off');
  }

  wire() {
    const { el, actions } = this;
    for (const slider of [el.time, el['thr-pos'], el['thr-neg'], el['cut-depth'], el['eye-sep']]) {
      slider.addEventListener('pointerdown', () => { slider.dataset.held = '1'; });
      for (const done of ['pointerup', 'pointercancel', 'change']) {
        slider.addEventListener(done, () => { slider.dataset.held = '0'; });
      }
    }
    el.play.addEventListener('click', () => actions.key(0));
    el.time.addEventListener('input', () => actions.set({ time: Number(el.time.value), playing: false }));
    el['thr-pos'].addEventListener('input', () => actions.set({ threshold_pos: Number(el['thr-pos'].value) }));
    el['thr-neg'].addEventListener('input', () => actions.set({ threshold_neg: Number(el['thr-neg'].value) }));
    el.mode.addEventListener('change', () => actions.set({ mode: el.mode.value }));
    el.preset.addEventListener('change', () => actions.set({ preset: el.preset.value }));
    el.lut.addEventListener('change', () => {
      if (el.lut.value === LUT_FILE_OPTION) {
        el['lut-file'].value = '';
        el['lut-file'].click();
        show(el.lut, this.lastState ? this.lastState.lut : '');  // until a file is chosen
      } else {
        actions.set({ lut: el.lut.value });
      }
    });
    el['lut-file'].addEventListener('change', () => {
      const file = el['lut-file'].files[0];
      if (file) actions.loadLut(file);
    });
    el.skip.addEventListener('change', () => actions.set({ skip: el.skip.checked }));
    el.reuse.addEventListener('change', () => actions.set({ reuse: el.reuse.checked }));
    el.ert.addEventListener('change', () => actions.set({ ert: el.ert.checked }));
    el.cut.addEventListener('change', () => actions.set({ cut: el.cut.checked }));
    el['cut-depth'].addEventListener('input', () => actions.set({ cut_depth: Number(el['cut-depth'].value) }));
    el.stereo.addEventListener('change', () => actions.set({ stereo: el.stereo.value }));
    el['eye-sep'].addEventListener('input', () => actions.set({ eye_separation: Number(el['eye-sep'].value) }));
    el.collapse.addEventListener('click', () => actions.key(7));  // Tab: the module's "panel" switch
    el['help-button'].addEventListener('click', () => actions.key(20));
    el['url-form'].addEventListener('submit', (e) => {
      e.preventDefault();
      if (el.url.value.trim()) actions.openUrl(el.url.value.trim());
    });
    el.file.addEventListener('change', () => {
      if (el.file.files[0]) actions.openFile(el.file.files[0]);
    });
    el.save.addEventListener('click', () => actions.saveImage());
    el['copy-link'].addEventListener('click', () => actions.copyLink());
  }

  // A new file: the lists it offers and the slider ranges.
  setFile(info, url) {
    const { el } = this;
    fillSelect(el.mode, info.modes);
    fillSelect(el.preset, info.presets);
    fillSelect(el.lut, [...info.luts, LUT_FILE_OPTION]);
    el.time.max = String(Math.max(0, info.timesteps - 1));
    el.url.value = url || '';
    this.lastState = null;
  }

  setBackend(text) {
    this.el.backend.textContent = text;
  }

  setProgress({ bytes, size, steps, timesteps }) {
    const mb = (n) => (n / 1048576).toFixed(n < 10485760 ? 1 : 0);
    this.el['progress-text'].textContent =
      `${mb(bytes)} MB loaded of ${mb(size)} MB · ${steps}/${timesteps} steps in memory`;
    this.el['progress-bar'].max = Math.max(1, timesteps);
    this.el['progress-bar'].value = steps;
  }

  // The time between the last drawn frames, for the readout.
  frameDrawn(now) {
    this.frameTimes.push(now);
    if (this.frameTimes.length > 120) this.frameTimes.shift();
  }

  setHelp(bindings) {
    const rows = bindings.map(([input, what]) => {
      const tr = document.createElement('tr');
      const th = document.createElement('th');
      th.scope = 'row';
      th.textContent = input;
      const td = document.createElement('td');
      td.textContent = what;
      tr.append(th, td);
      return tr;
    });
    this.el['help-table'].replaceChildren(...rows);
  }

  update(state, now) {
    const { el } = this;
    const last = this.lastState;
    this.lastState = state;
    el.play.textContent = state.playing ? 'pause' : 'play';
    el.play.setAttribute('aria-pressed', String(state.playing));
    el['time-text'].textContent =
      `t = ${state.seconds.toFixed(1)} s · step ${state.time}/${state.timesteps}`;
    show(el.time, state.time);
    el.time.setAttribute('aria-valuetext', el['time-text'].textContent);
    if (!last || last.threshold_max_pos !== state.threshold_max_pos || last.threshold_max_neg !== state.threshold_max_neg ||
        last.threshold_floor !== state.threshold_floor) {
      // from prep's floor to just above the strongest activity, as the desktop's sliders
      const floor = String(state.threshold_floor ?? 0);
      el['thr-pos'].min = el['thr-neg'].min = floor;
      el['thr-pos'].max = String(state.threshold_max_pos);
      el['thr-neg'].max = String(state.threshold_max_neg);
    }
    if ((!last || last.radius !== state.radius) && state.radius > 0) {
      el['cut-depth'].min = String(-state.radius);  // the cut moves through the volume's bounding sphere
      el['cut-depth'].max = String(state.radius);
    }
    show(el['thr-pos'], state.threshold_pos);
    show(el['thr-neg'], state.threshold_neg);
    el['thr-pos-value'].textContent = fmt(state.threshold_pos);
    el['thr-neg-value'].textContent = fmt(state.threshold_neg);
    show(el.mode, state.mode);
    this.showChoice(el.preset, state.preset);
    this.showChoice(el.lut, state.lut);
    show(el.skip, state.skip);
    show(el.reuse, state.reuse);
    show(el.ert, state.ert);
    show(el.cut, state.cut);
    el['cut-depth'].disabled = !state.cut;
    show(el['cut-depth'], state.cut_depth);
    el['cut-depth-value'].textContent = `${fmt(state.cut_depth)} mm`;
    show(el.stereo, state.stereo);
    el['eye-sep'].disabled = state.stereo === 'off';
    show(el['eye-sep'], state.eye_separation);
    el['eye-sep-value'].textContent = `${fmt(state.eye_separation)} mm`;
    this.showReadout(state, now);
    const open = state.panel !== false;
    el.panel.classList.toggle('collapsed', !open);
    document.body.classList.toggle('panel-collapsed', !open);
    el.collapse.setAttribute('aria-expanded', String(open));
    el.help.hidden = !state.help;
  }

  // A select shows a value it may not list (a custom preset, a loaded .lut): add it.
  showChoice(select, value) {
    if (value === undefined || value === null) return;
    if (![...select.options].some((o) => o.value === value)) {
      const extra = new Option(value, value);
      const fileOption = [...select.options].find((o) => o.value === LUT_FILE_OPTION);
      select.insertBefore(extra, fileOption || null);
    }
    show(select, value);
  }

  // fps over the frames drawn in the last second (the module draws nothing while still).
  showReadout(state, now) {
    const recent = this.frameTimes.filter((t) => now - t < 1);
    let text;
    if (recent.length > 2) {
      const fps = (recent.length - 1) / (recent[recent.length - 1] - recent[0]);
      text = `${fps.toFixed(fps < 10 ? 1 : 0)} fps · frame ${fmt(state.frame_ms)} ms`;
      if (state.scale && state.scale < 1) text += ` · resolution ×${fmt(state.scale, 2)}`;
    } else {
      text = `still · last frame ${fmt(state.frame_ms)} ms`;
    }
    if (state.message) text += ` · ${state.message}`;
    if (this.el.readout.textContent !== text) this.el.readout.textContent = text;
  }

  showLink(url) {
    const field = this.el['link-text'];
    field.hidden = false;
    field.value = url;
    field.focus();
    field.select();
  }
}
