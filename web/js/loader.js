// The .bcv arrives in byte ranges: from a URL by HTTP Range requests, or from a local File by
// File.slice. Both are a "source" with one method, read(offset, size) -> Uint8Array; the
// loader feeds the module what bc_file_open asks for, then the static ranges, then time
// steps around the one shown, within a memory budget.

const STALL_MS = 30000;            // a request that brings no bytes for this long is abandoned
const WHOLE_BODY_LIMIT = 64 << 20; // a server without Range support is tolerated up to this size
const PROBE_BYTES = 64;
// The end of the file holds the section table, the metadata and the activity's union
// bounds: one suffix request, sent with the header's, brings what bc_file_open asks for.
const TAIL_BYTES = 512 << 10;
const PROGRESS_MS = 100;           // progress reports at most this often (each one touches the DOM)
const MERGE_GAP = 4096;            // ranges closer than this are fetched as one request
const MAX_REQUEST_BYTES = 16 << 20; // one merged request at most (the static ranges)
const PREFETCH_BYTES = 4 << 20;     // a prefetch request: small, so the nearest steps come first
const MAX_IN_FLIGHT = 3;
const DIRECTION_STEP = 8;           // a step change this small shows the playback direction

export class LoadError extends Error {}

const rangeUnsupported = (url) => new LoadError(
  `${url}: the server does not support HTTP Range requests (it answered 200 to a Range request); ` +
  'serve the folder with `./run web serve`');

function httpError(url, res) {
  return new LoadError(`${url}: HTTP ${res.status} ${STATUS_TEXT[res.status] || res.statusText}`.trimEnd());
}

// The standard reason phrases (HTTP/2 carries none, and servers word their own).
const STATUS_TEXT = {
  400: 'Bad Request', 401: 'Unauthorized', 403: 'Forbidden', 404: 'Not Found', 410: 'Gone',
  416: 'Range Not Satisfiable', 500: 'Internal Server Error', 502: 'Bad Gateway', 503: 'Service Unavailable',
};

// fetch with a stall timer that restarts on every chunk of the body. onBytes(n) reports progress.
async function fetchBytes(url, { range, expectSize, maxBody, onBytes, signal }) {
  const controller = new AbortController();
  const abortOuter = () => controller.abort();
  signal?.addEventListener('abort', abortOuter);
  let stalled = false;
  let timer = 0;
  const arm = () => {
    clearTimeout(timer);
    timer = setTimeout(() => { stalled = true; controller.abort(); }, STALL_MS);
  };
  const fail = (e) => {
    if (e instanceof LoadError) return e;
    if (stalled) return new LoadError(`${url}: network error: no bytes for ${STALL_MS / 1000} s, the request was abandoned`);
    if (signal?.aborted) return new LoadError(`${url}: cancelled`);
    return new LoadError(`${url}: network error: ${e.message}`);
  };
  arm();
  try {
    // range [a, b], or [-n] for the file's last n bytes
    const headers = range ? { Range: range.length === 1 ? `bytes=${range[0]}` : `bytes=${range[0]}-${range[1]}` } : {};
    const res = await fetch(url, { headers, signal: controller.signal });
    if (res.status !== 206 && res.status !== 200) throw httpError(url, res);
    const contentLength = Number(res.headers.get('Content-Length') ?? NaN);
    let total = null;
    if (range && res.status === 206) {
      const m = /^bytes\s+(\d+)-(\d+)\/(\d+|\*)$/i.exec(res.headers.get('Content-Range') || '');
      if (!m) throw new LoadError(`${url}: the server answered 206 without a readable Content-Range header` +
        ' (a server on another origin must list it in Access-Control-Expose-Headers)');
      const [start, end] = [Number(m[1]), Number(m[2])];
      total = m[3] === '*' ? null : Number(m[3]);
      const suffix = range.length === 1;
      const wantedStart = suffix ? Math.max(0, (total ?? 0) + range[0]) : range[0];
      const wantedEnd = suffix ? (total ?? 0) - 1 : total === null ? range[1] : Math.min(range[1], total - 1);
      if (start !== wantedStart || end !== wantedEnd || (suffix && total === null)) {
        throw new LoadError(`${url}: the server sent bytes ${start}-${end} for a request of ${range[0]}-${range[1]}`);
      }
    } else if (range) {
      // 200 to a Range request: the whole file is coming. Only a small one is accepted.
      if (!(maxBody > 0) || contentLength > maxBody) throw rangeUnsupported(url);
    }
    const limit = res.status === 206 ? (expectSize ?? Infinity) : (maxBody ?? Infinity);
    const body = await readBody(res, limit, contentLength, arm, onBytes);
    if (body === null) throw rangeUnsupported(url);
    if (res.status === 206 && expectSize !== undefined && body.length !== expectSize) {
      throw new LoadError(`${url}: the server sent ${body.length} bytes of the ${expectSize} requested (truncated)`);
    }
    return { status: res.status, total, body, start: res.status === 206 && range?.length === 1 ? total - body.length : 0 };
  } catch (e) {
    throw fail(e);
  } finally {
    clearTimeout(timer);
    signal?.removeEventListener('abort', abortOuter);
  }
}

// Reads a body chunk by chunk into one buffer; null when it grows past limit.
async function readBody(res, limit, contentLength, onChunk, onBytes) {
  const reader = res.body.getReader();
  const chunks = [];
  let length = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    onChunk();
    length += value.length;
    if (length > limit) {
      reader.cancel();
      return null;
    }
    chunks.push(value);
    onBytes?.(value.length);
  }
  if (chunks.length === 1) return chunks[0];
  const out = new Uint8Array(Number.isFinite(contentLength) && contentLength === length ? contentLength : length);
  let at = 0;
  for (const c of chunks) { out.set(c, at); at += c.length; }
  return out;
}

// A URL source. The first request (bytes 0-63) learns the size from Content-Range, and the
// file's tail comes at the same time; a server that answers with the whole (small) file
// becomes a source over those bytes.
export async function openUrlSource(url, { onBytes, signal }) {
  const probing = fetchBytes(url, { range: [0, PROBE_BYTES - 1], maxBody: WHOLE_BODY_LIMIT, onBytes, signal });
  // The tail is only a head start: when it fails, bc_file_open asks for what it needs.
  const tailing = fetchBytes(url, { range: [-TAIL_BYTES], maxBody: WHOLE_BODY_LIMIT, onBytes, signal }).catch(() => null);
  const probe = await probing;
  if (probe.status === 200) return { ...bytesSource(url, probe.body), whole: probe.body };
  if (probe.total === null) throw new LoadError(`${url}: the server did not say the file's size (Content-Range: .../*)`);
  const tail = await tailing;
  return {
    name: url,
    size: probe.total,
    head: probe.body,
    tail: tail && tail.status === 206 && tail.total === probe.total ? { offset: tail.start, bytes: tail.body } : null,
    read: async (offset, size) => (await fetchBytes(url, {
      range: [offset, offset + size - 1], expectSize: size, onBytes, signal,
    })).body,
  };
}

function bytesSource(name, bytes) {
  return { name, size: bytes.length, read: async (offset, size) => bytes.subarray(offset, offset + size) };
}

// A local file (picker or drop): slices are read on demand, so a multi-GB file is not copied.
export function openFileSource(file, { onBytes }) {
  return {
    name: file.name,
    size: file.size,
    read: async (offset, size) => {
      try {
        const bytes = new Uint8Array(await file.slice(offset, offset + size).arrayBuffer());
        onBytes?.(bytes.length);
        return bytes;
      } catch (e) {
        throw new LoadError(`${file.name}: could not read the file: ${e.message}`);
      }
    },
  };
}

// Sorted, merged [offset, size] ranges, each with the pieces it covers.
export function mergeRanges(ranges) {
  const sorted = ranges.filter(([, size]) => size > 0).sort((a, b) => a[0] - b[0]);
  const merged = [];
  for (const [offset, size] of sorted) {
    const last = merged[merged.length - 1];
    if (last && offset <= last.end + MERGE_GAP && offset + size - last.offset <= MAX_REQUEST_BYTES) {
      last.end = Math.max(last.end, offset + size);
      last.pieces.push([offset, size]);
    } else {
      merged.push({ offset, end: offset + size, pieces: [[offset, size]] });
    }
  }
  return merged;
}

export class Loader {
  // api: wrapModule(); source: openUrlSource/openFileSource; budgetBytes: memory for steps.
  constructor(api, source, { budgetBytes, onProgress }) {
    this.api = api;
    this.source = source;
    this.budgetBytes = budgetBytes;
    this.onProgress = onProgress || (() => {});
    this.bytesLoaded = 0;
    this.inFlight = new Map();  // step -> promise of its request
    this.requests = 0;          // prefetch requests now running
    this.resident = new Set();
    this.direction = 1;
    this.lastWanted = -1;
    this.pinned = null;         // steps a script needs: never evicted
    this.failure = null;
    this.closed = false;
  }

  countBytes(n) {
    this.bytesLoaded += n;
    const now = performance.now();
    if (now - (this.lastProgress ?? -Infinity) < PROGRESS_MS) return;
    this.lastProgress = now;
    this.progress();
  }

  progress() {
    this.onProgress({
      bytes: this.bytesLoaded,
      size: this.source ? this.source.size : 0,
      steps: this.resident.size,
      timesteps: this.info ? this.info.timesteps : 0,
    });
  }

  async supplyRanges(ranges) {
    for (const group of mergeRanges(ranges)) {
      const bytes = await this.source.read(group.offset, group.end - group.offset);
      if (this.closed) return;
      for (const [offset, size] of group.pieces) {
        this.api.supply(offset, bytes.subarray(offset - group.offset, offset - group.offset + size));
      }
    }
  }

  // Header, section table, metadata: whatever bc_file_open asks for, until it opens.
  async open() {
    const { api, source } = this;
    api.fileBegin(source.size, source.name);
    if (source.whole) api.supply(0, source.whole);
    else if (source.head) api.supply(0, source.head);
    if (source.tail) api.supply(source.tail.offset, source.tail.bytes);
    while (api.fileOpen() === 1) {
      const { offset, size } = api.need();
      await this.supplyRanges([[offset, size]]);
      if (this.closed) throw new LoadError(`${source.name}: cancelled`);
    }
    this.info = api.fileInfo();
    this.staticBytes = this.info.static_ranges.reduce((sum, [, size]) => sum + size, 0);
    // A file supplied whole has every step already.
    if (source.whole) for (let t = 0; t < this.info.timesteps; t++) if (api.stepResident(t)) this.resident.add(t);
    this.progress();
    return this.info;
  }

  async loadStatic() {
    await this.supplyRanges(this.info.static_ranges);
  }

  // How many steps the budget holds (at least the one shown and the next).
  get stepCapacity() {
    const free = this.budgetBytes - this.staticBytes;
    return Math.max(2, Math.floor(free / Math.max(1, this.info.step_bytes)));
  }

  isResident(t) {
    return this.resident.has(t) && this.api.stepResident(t);
  }

  // Fetches steps (merged into as few requests as the file's layout allows).
  fetchSteps(steps) {
    const work = (async () => {
      const ranges = steps.flatMap((t) => this.api.stepRanges(t));
      await this.supplyRanges(ranges);
      if (this.closed) return;
      for (const t of steps) if (this.api.stepResident(t)) this.resident.add(t);
      this.progress();
    })();
    const done = work.finally(() => { for (const t of steps) this.inFlight.delete(t); });
    for (const t of steps) this.inFlight.set(t, done);
    done.catch((e) => { if (!this.closed) this.failure = e; });
    return done;
  }

  // The step to show now, fetched ahead of everything else.
  ensureStep(t) {
    if (this.isResident(t)) return Promise.resolve();
    this.makeRoom(this.keepOrder(t), 1);
    return this.inFlight.get(t) ?? this.fetchSteps([t]);
  }

  // Every step of a list (a script's), kept resident whatever the budget.
  async ensureSteps(steps) {
    this.pinned = new Set(steps);
    const missing = steps.filter((t) => !this.isResident(t) && !this.inFlight.has(t)).sort((a, b) => a - b);
    const perRequest = this.stepsPerRequest();
    const runs = [];
    for (let i = 0; i < missing.length; i += perRequest) runs.push(missing.slice(i, i + perRequest));
    const worker = async () => { while (runs.length) await this.fetchSteps(runs.shift()); };
    await Promise.all(Array.from({ length: MAX_IN_FLIGHT }, worker));
    await Promise.all(steps.map((t) => this.inFlight.get(t)).filter(Boolean));
  }

  stepsPerRequest() {
    return Math.max(1, Math.floor(PREFETCH_BYTES / Math.max(1, this.info.step_bytes)));
  }

  // Steps in the order they will be shown from t on, in the playback direction, wrapping.
  keepOrder(t) {
    const n = this.info.timesteps;
    const count = Math.min(n, this.stepCapacity);
    const order = [];
    for (let i = 0; i < count; i++) order.push((((t + i * this.direction) % n) + n) % n);
    return order;
  }

  // Evicts resident steps outside the keep window until `adding` more steps fit the budget:
  // the farthest from the step shown (order[0]) along the playback direction first, so the
  // steps just played go before the ones about to be.
  makeRoom(order, adding) {
    const keep = new Set(order);
    const n = this.info.timesteps;
    const ahead = (s) => ((((s - order[0]) * this.direction) % n) + n) % n;
    const outside = [...this.resident].filter((s) => !keep.has(s) && !this.pinned?.has(s))
      .sort((a, b) => ahead(b) - ahead(a));
    while (this.resident.size + this.inFlight.size + adding > this.stepCapacity && outside.length) {
      const s = outside.shift();
      if (this.api.evictStep(s)) this.resident.delete(s);
    }
  }

  // Called every frame with the step shown: keeps a few requests in flight for the steps
  // after it, nearest first, each request a run of consecutive steps.
  pump(wanted) {
    if (this.closed || !this.info || this.failure) return;
    if (this.lastWanted >= 0 && wanted !== this.lastWanted) {
      // Playback and the arrow keys move a few steps at a time; a jump says nothing.
      const n = this.info.timesteps;
      const forward = ((wanted - this.lastWanted) % n + n) % n;
      if (forward <= DIRECTION_STEP) this.direction = 1;
      else if (n - forward <= DIRECTION_STEP) this.direction = -1;
    }
    this.lastWanted = wanted;
    const order = this.keepOrder(wanted);
    const perRequest = this.stepsPerRequest();
    let i = 0;
    while (this.requests < MAX_IN_FLIGHT && i < order.length) {
      while (i < order.length && (this.resident.has(order[i]) || this.inFlight.has(order[i]))) i++;
      if (i >= order.length) break;
      const run = [order[i++]];
      while (i < order.length && run.length < perRequest && !this.resident.has(order[i]) &&
             !this.inFlight.has(order[i])) run.push(order[i++]);
      this.makeRoom(order, run.length);
      if (this.resident.size + this.inFlight.size + run.length > this.stepCapacity) break;
      this.requests++;
      this.fetchSteps(run).finally(() => { this.requests--; }).catch(() => {});
    }
  }

  close() {
    this.closed = true;
  }
}
