// The camera view: WS /ws/video, the pod's image with the detection boxes of that same frame.
//
// Each frame is one binary message: a 4-byte big-endian header length, the UTF-8 JSON header,
// then the JPEG; the page answers "ack" when it has drawn one, and the server sends the next
// (the newest it has) then: one frame in flight, so no socket buffer holds stale frames.
// The image is decoded (createImageBitmap of a Blob) and drawn with the overlay of the header
// that came with it: the boxes (identity, confidence, colour by identity), the laser spot, the
// HFOV and the mode.  A frame that arrives while one is decoding replaces any frame still
// waiting (newest wins).
//
// Off the page's main thread: this same module, started as a module worker, owns the socket
// and draws on the canvas handed over to it (transferControlToOffscreen), so that the page's
// other work (the map, the 3D scene in its iframe, the state stream) does not delay the frames.
// Where a browser cannot, the same pipeline runs on the main thread.  The worker reports each
// frame drawn; the page keeps the frame id of the image drawn (canvas.dataset.frameId) and of
// the boxes drawn (dataset.boxesFrameId).
//
// Latency: from the frame's server wall time (header.wall_time, when it was rendered or
// decoded) to the draw (performance.timeOrigin + performance.now() right after it); the browser
// and the server must share a clock (loopback, or an NTP-synchronised host).  The last
// LATENCY_KEEP figures are kept in window.auslunCamera.latencies (ms), the drawn frames in
// window.auslunCamera.frames; the panel shows the p50 of the last P50_WINDOW.
// Text messages ({"type": "status"}) say why no frame comes; after NO_VIDEO_MS without a frame
// the view says "no video".  Reconnects by itself, backing off from 0.5 s to 5 s.
//
// The replay (replay_camera.js) takes the view over with setCameraReplay(true): the socket is
// closed (no live frame is drawn, none is made for this page) until setCameraReplay(false), and
// drawRecordedFrame(buf) draws a recorded frame (the same packed message, from GET
// api/runs/{id}/frames/{t_s}) through the same decoding and overlay, labelled as a recorded
// frame at its mission time, never as live.  A recorded frame takes no designation
// (canvas.dataset.frameId is emptied; dataset.recordedT holds its mission time); its drawn reports
// go to window.auslunCamera.recorded, not to .frames or the latency figures.
import { $ } from './util.js';
import { modeColour } from './config.js';

const LATENCY_KEEP = 1000;
const P50_WINDOW = 50;
const NO_VIDEO_MS = 2000;
const IN_WORKER = typeof WorkerGlobalScope !== 'undefined' && self instanceof WorkerGlobalScope;

// ------------------------------------------------------------------ the pipeline (worker or page)
// The socket, the decoding and the drawing on `canvas` (an OffscreenCanvas in the worker);
// `report(msg)` gets {type: 'drawn' | 'status' | 'open' | 'closed', ...}.
function startPipeline(canvas, url, report) {
  const RETRY_MIN_MS = 500;
  const RETRY_MAX_MS = 5000;
  const DEFAULT_BOX_ASPECT = 3;  // the detector gives a box's width only: its height is drawn at this aspect if unknown
  const IDENTITY_COLOURS = { target: '#ff3b30', usv: '#2f9bff', other: '#ffb000' };
  const LASER_COLOUR = '#3dff6e';
  const ctx = canvas.getContext('2d');
  const decoder = new TextDecoder();
  const colourOf = (identity) => IDENTITY_COLOURS[identity] || '#d0d0d0';
  let socket = null;
  let retryMs = RETRY_MIN_MS;
  let pending = null;
  let decoding = false;
  let skipped = 0;
  let decodeErrors = 0;
  let imageFrameId = '';
  let boxesFrameId = '';
  let live = true;  // false while a replay has the view: the socket closed, no live frame drawn
  let generation = 0;  // the page's count of clears: a recorded frame is drawn only if none came after it

  ctx.fillStyle = '#0b0f14';
  ctx.fillRect(0, 0, canvas.width, canvas.height);

  function drawLabel(text, x, y, colour, scale) {
    ctx.font = `${Math.round(26 * scale)}px ui-monospace, monospace`;
    const w = ctx.measureText(text).width + 10 * scale;
    const h = 33 * scale;
    const top = Math.max(0, y - h);
    const left = Math.max(0, Math.min(x, canvas.width - w));  // a box at the edge keeps its label in view
    ctx.fillStyle = 'rgba(0, 0, 0, 0.6)';
    ctx.fillRect(left, top, w, h);
    ctx.fillStyle = colour;
    ctx.textBaseline = 'middle';
    ctx.fillText(text, left + 5 * scale, top + h / 2);
  }

  // The overlay of one header: boresight, boxes, laser spot, HFOV and mode.  Sets the frame id
  // whose boxes were drawn ('' when the header has no detector output for its frame).
  function drawOverlay(header, W, H, recorded) {
    const scale = W / 1280;
    ctx.strokeStyle = 'rgba(255, 255, 255, 0.45)';
    ctx.lineWidth = 1.5 * scale;
    ctx.beginPath();
    ctx.moveTo(W / 2 - 14 * scale, H / 2); ctx.lineTo(W / 2 + 14 * scale, H / 2);
    ctx.moveTo(W / 2, H / 2 - 14 * scale); ctx.lineTo(W / 2, H / 2 + 14 * scale);
    ctx.stroke();
    const aspects = header.box_aspect || {};
    const boxes = Array.isArray(header.boxes) ? header.boxes : null;
    for (const b of boxes || []) {
      const colour = colourOf(b.identity);
      const w = Math.max(4 * scale, b.width * W);
      const h = w / (aspects[b.identity] || DEFAULT_BOX_ASPECT);
      const x = (b.u + 1) / 2 * W - w / 2;
      const y = (b.v + 1) / 2 * H - h / 2;
      ctx.strokeStyle = colour;
      ctx.lineWidth = 3 * scale;
      ctx.strokeRect(x, y, w, h);
      drawLabel(`${b.identity} ${Math.round(100 * b.confidence)}%`, x, y - 2 * scale, colour, scale);
    }
    const laser = header.laser;
    if (laser) {
      const x = (laser.u + 1) / 2 * W;
      const y = (laser.v + 1) / 2 * H;
      ctx.strokeStyle = LASER_COLOUR;
      ctx.lineWidth = 2.5 * scale;
      ctx.beginPath();
      ctx.arc(x, y, 9 * scale, 0, 2 * Math.PI);
      ctx.stroke();
      if (laser.new) {
        ctx.fillStyle = LASER_COLOUR;
        ctx.beginPath();
        ctx.arc(x, y, 3.5 * scale, 0, 2 * Math.PI);
        ctx.fill();
      }
      drawLabel(`laser ${laser.range_m.toFixed(1)} m`, x + 12 * scale, y - 10 * scale, LASER_COLOUR, scale);
    }
    const fov = typeof header.hfov_deg === 'number' ? `HFOV ${header.hfov_deg.toFixed(2)}°` : 'HFOV –';
    const t = typeof header.t_s === 'number' ? `t ${header.t_s.toFixed(1)} s` : '';
    drawLabel(`${header.mode || '–'}  ${fov}  ${t}  #${header.frame_id}`, 8 * scale, 40 * scale, '#ffffff', scale);
    if (recorded) {
      const at = typeof header.t_s === 'number' ? header.t_s.toFixed(2) : '–';
      drawLabel(`REPLAY: recorded frame at t = ${at} s, not live`, 8 * scale, 74 * scale, '#ffd43b', scale);
    }
    if (!boxes) drawLabel('no detector output for this frame', 8 * scale, (recorded ? 108 : 74) * scale, '#ffd43b', scale);
    boxesFrameId = boxes ? String(header.frame_id) : '';
  }

  function draw(header, bitmap, decodeMs, receivedAt, meta) {
    const W = bitmap.width;
    const H = bitmap.height;
    if (canvas.width !== W) canvas.width = W;
    if (canvas.height !== H) canvas.height = H;
    ctx.drawImage(bitmap, 0, 0);
    bitmap.close();
    imageFrameId = String(header.frame_id);
    drawOverlay(header, W, H, Boolean(meta));
    const drawnAt = performance.timeOrigin + performance.now();
    report({
      recorded: Boolean(meta), request: meta ? meta.request : null, generation: meta ? meta.generation : null,
      drawn_at_ms: drawnAt,
      type: 'drawn', frame_id: header.frame_id, image_frame_id: imageFrameId, boxes_frame_id: boxesFrameId,
      t_s: header.t_s, source: header.source, mode: header.mode, hfov_deg: header.hfov_deg, width: W, height: H,
      boxes: Array.isArray(header.boxes) ? header.boxes.length : null,
      box_list: Array.isArray(header.boxes) ? header.boxes : [],
      latency_ms: drawnAt - 1000 * header.wall_time, received_ms: receivedAt - 1000 * header.wall_time,
      decode_ms: decodeMs,
      tick_latency_ms: typeof header.tick_wall_time === 'number' ? drawnAt - 1000 * header.tick_wall_time : null,
      skipped, decode_errors: decodeErrors,
    });
  }

  // The server sends the next frame when this one is drawn (one frame in flight).
  function ack() {
    if (socket && socket.readyState === WebSocket.OPEN) socket.send('ack');
  }

  // Decode the newest waiting frame, draw it, repeat while frames came meanwhile.
  async function pump() {
    decoding = true;
    try {
      while (pending) {
        const { header, blob, receivedAt, meta } = pending;
        pending = null;
        if (!meta && !live) continue;  // a live frame that came before the replay took the view
        let bitmap;
        const t0 = performance.now();
        try {
          bitmap = await createImageBitmap(blob);
        } catch (_) {
          decodeErrors += 1;
          ack();
          continue;
        }
        if (!meta && !live) { bitmap.close(); continue; }
        if (meta && (live || meta.generation !== generation)) { bitmap.close(); continue; }  // no longer wanted
        draw(header, bitmap, performance.now() - t0, receivedAt, meta);
        if (!meta) ack();
      }
    } finally {
      decoding = false;
    }
  }

  // A packed frame (header length, JSON header, JPEG): a live one from the socket (meta null), or
  // a recorded one of the replay (meta: {request}).  The newest waiting one is decoded next.
  function onFrame(buf, meta = null) {
    if (buf.byteLength < 4) return;
    const n = new DataView(buf).getUint32(0, false);
    if (buf.byteLength < 4 + n) return;
    let header;
    try { header = JSON.parse(decoder.decode(new Uint8Array(buf, 4, n))); } catch (_) { return; }
    if (!meta && !live) return;
    if (pending) skipped += 1;
    const receivedAt = performance.timeOrigin + performance.now();
    pending = { header, receivedAt, meta, blob: new Blob([new Uint8Array(buf, 4 + n)], { type: 'image/jpeg' }) };
    if (!decoding) pump();
  }

  let retryTimer = null;
  function connect() {
    retryTimer = null;
    if (!live) return;
    const retry = () => {
      if (!live) return;
      retryTimer = setTimeout(connect, retryMs);
      retryMs = Math.min(RETRY_MAX_MS, retryMs * 2);
    };
    let ws;
    try { ws = new WebSocket(url); } catch (_) {
      report({ type: 'status', state: 'cannot open the video stream' });
      retry();
      return;
    }
    ws.binaryType = 'arraybuffer';
    socket = ws;
    ws.onopen = () => {
      retryMs = RETRY_MIN_MS;
      report({ type: 'open' });
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data !== 'string') { onFrame(ev.data); return; }
      let msg;
      try { msg = JSON.parse(ev.data); } catch (_) { return; }
      if (msg && msg.type === 'status') report(msg);
    };
    ws.onclose = () => {
      report({ type: 'closed' });
      retry();
    };
    ws.onerror = () => { /* onclose follows */ };
  }

  // The replay's control: {type: 'live', on} (off: the socket closed until on again),
  // {type: 'frame', buf, request} (a recorded frame to draw) and {type: 'clear'} (none to show).
  function control(msg) {
    if (msg.type === 'frame') {
      if (!live && msg.generation === generation) onFrame(msg.buf, { request: msg.request ?? null, generation });
      return;
    }
    if (msg.type === 'clear') {  // no recorded frame to show: none is left on the canvas
      generation = msg.generation;
      if (pending && pending.meta) pending = null;
      ctx.fillStyle = '#0b0f14';
      ctx.fillRect(0, 0, canvas.width, canvas.height);
      return;
    }
    if (msg.type !== 'live' || Boolean(msg.on) === live) return;
    live = Boolean(msg.on);
    if (!live) {
      if (pending && !pending.meta) pending = null;
      if (retryTimer !== null) { clearTimeout(retryTimer); retryTimer = null; }
      if (socket) {
        const ws = socket;
        socket = null;
        ws.onclose = null;  // closed on purpose: no "closed" report, no retry
        ws.onmessage = null;
        ws.close();
      }
    } else {
      if (pending && pending.meta) pending = null;
      retryMs = RETRY_MIN_MS;
      connect();
    }
  }

  connect();
  return control;
}

// ------------------------------------------------------------------ the page
const view = {
  latencies: [],    // ms, frame rendered (server) -> drawn, newest last
  frames: [],       // the 'drawn' reports: frame_id, image_frame_id, boxes_frame_id, t_s, latency_ms, decode_ms, ...
  drawn: 0,
  skipped: 0,       // frames replaced before they were decoded
  status: null,     // the last status message
  open: false,
  offscreen: false, // drawn by a worker
  lastFrameAt: 0,   // performance.now() of the last report of a frame drawn
  replay: false,    // a replay has the view (setCameraReplay)
  recorded: [],     // the 'drawn' reports of the replay's recorded frames (t_s, frame_id, request, drawn_at_ms, ...)
};
let control = null;  // the pipeline's control (posted to the worker, or called on this thread)
let recGeneration = 0;  // the replay's clears so far: a report of a recorded frame drawn before the last is stale

function percentile(values, q) {
  if (!values.length) return NaN;
  const s = [...values].sort((a, b) => a - b);
  return s[Math.min(s.length - 1, Math.max(0, Math.ceil(q * s.length) - 1))];
}

function setText(id, text) {
  const el = $(id);
  if (el && el.textContent !== text) el.textContent = text;
}

function showNoVideo(reason) {
  const el = $('cam-novideo');
  el.hidden = false;
  el.textContent = reason ? `no video (${reason})` : 'no video';
  setText('cam-state', 'no video');
  $('cam-state').className = 'cam-pill bad';
}

function onRecordedDrawn(msg) {
  if (!view.replay || msg.generation !== recGeneration) return;
  const canvas = $('cam-canvas');
  canvas.dataset.frameId = '';  // no designation on a recorded frame
  canvas.dataset.recordedT = String(msg.t_s);
  canvas.dataset.recordedFrameId = msg.image_frame_id;
  canvas.dataset.boxesFrameId = msg.boxes_frame_id;
  view.recorded.push(msg);
  if (view.recorded.length > LATENCY_KEEP) view.recorded.splice(0, view.recorded.length - LATENCY_KEEP);
  $('cam-novideo').hidden = true;
  setText('cam-state', 'recorded');
  $('cam-state').className = 'cam-pill rec';
  const mode = $('cam-mode');
  const m = msg.mode || '–';
  if (mode.textContent !== m) {
    mode.textContent = m;
    mode.style.background = modeColour(m);
  }
  setText('cam-fov', typeof msg.hfov_deg === 'number' ? `HFOV ${msg.hfov_deg.toFixed(2)}°` : 'HFOV –');
  setText('cam-frame', `recorded frame at t = ${typeof msg.t_s === 'number' ? msg.t_s.toFixed(2) : '–'} s`);
  setText('cam-latency', 'latency –');
}

function onDrawn(msg) {
  if (msg.recorded) { onRecordedDrawn(msg); return; }
  if (view.replay) return;
  const canvas = $('cam-canvas');
  canvas.dataset.frameId = msg.image_frame_id;
  canvas.dataset.boxesFrameId = msg.boxes_frame_id;
  delete canvas.dataset.recordedT;
  delete canvas.dataset.recordedFrameId;
  view.drawn += 1;
  view.skipped = msg.skipped;
  view.lastFrameAt = performance.now();
  view.latencies.push(msg.latency_ms);
  view.frames.push(msg);
  if (view.latencies.length > LATENCY_KEEP) view.latencies.splice(0, view.latencies.length - LATENCY_KEEP);
  if (view.frames.length > LATENCY_KEEP) view.frames.splice(0, view.frames.length - LATENCY_KEEP);
  $('cam-novideo').hidden = true;
  setText('cam-state', 'live');
  $('cam-state').className = 'cam-pill ok';
  const mode = $('cam-mode');
  const m = msg.mode || '–';
  if (mode.textContent !== m) {
    mode.textContent = m;
    mode.style.background = modeColour(m);
  }
  setText('cam-fov', typeof msg.hfov_deg === 'number' ? `HFOV ${msg.hfov_deg.toFixed(2)}°` : 'HFOV –');
  setText('cam-frame', `frame ${msg.frame_id}`);
  if (view.drawn % 5 === 1) {
    const p50 = percentile(view.latencies.slice(-P50_WINDOW), 0.5);
    setText('cam-latency', Number.isFinite(p50) ? `latency p50 ${p50.toFixed(0)} ms` : 'latency –');
  }
}

function onReport(msg) {
  if (msg.type === 'drawn') onDrawn(msg);
  else if (msg.type === 'status') view.status = msg;
  else if (msg.type === 'open') view.open = true;
  else if (msg.type === 'closed') {
    view.open = false;
    if (view.replay) return;
    view.status = { type: 'status', state: 'reconnecting' };
    showNoVideo('reconnecting'); // at once: the last image must not look live
  }
}

function watchdog() {
  if (view.replay) return;
  if (performance.now() - view.lastFrameAt > NO_VIDEO_MS) {
    showNoVideo(view.status && view.status.state);
    setText('cam-latency', 'latency –');
  }
}

function videoUrl() {
  const url = new URL('ws/video', document.baseURI);
  url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
  const fps = new URLSearchParams(window.location.search).get('video_fps');
  if (fps) url.searchParams.set('fps', fps);
  return url.toString();
}

// The replay takes the view (on) or gives it back to the live stream (off: "no video" at once,
// until a live frame is drawn: the recorded image must not look live).
export function setCameraReplay(on) {
  const was = view.replay;
  view.replay = Boolean(on);
  if (control) control({ type: 'live', on: !view.replay });
  if (view.replay && !was) {
    setText('cam-state', 'replay');
    $('cam-state').className = 'cam-pill rec';
    setText('cam-latency', 'latency –');
    $('cam-canvas').dataset.frameId = '';
  } else if (!view.replay && was) {
    const canvas = $('cam-canvas');
    delete canvas.dataset.recordedT;
    delete canvas.dataset.recordedFrameId;
    view.lastFrameAt = 0;
    setText('cam-frame', 'frame –');
    showNoVideo(view.status && view.status.state);
  }
}

// Draw a recorded frame (a packed message: its ArrayBuffer is handed over) while the replay has the view.
export function drawRecordedFrame(buf, request = null) {
  if (view.replay && control) control({ type: 'frame', buf, request, generation: recGeneration });
}

// A note over the camera image in the replay (why no recorded frame is shown); '' hides it.
// With clear, the canvas is emptied too (no frame of another time is left under the note).
export function showCameraNote(text, clear = false) {
  if (!view.replay) return;
  const el = $('cam-novideo');
  el.hidden = !text;
  if (text) {
    el.textContent = text;
    setText('cam-frame', 'frame –');
  }
  if (clear) {
    recGeneration += 1;
    if (control) control({ type: 'clear', generation: recGeneration });
    const canvas = $('cam-canvas');
    delete canvas.dataset.recordedT;
    delete canvas.dataset.recordedFrameId;
    canvas.dataset.boxesFrameId = '';
    setText('cam-state', 'replay');
  }
}

export function initCameraView() {
  const canvas = $('cam-canvas');
  if (!canvas) return;
  window.auslunCamera = view;
  showNoVideo();
  const url = videoUrl();
  let worker = null;
  if (typeof canvas.transferControlToOffscreen === 'function' && typeof Worker === 'function') {
    try {
      worker = new Worker(import.meta.url, { type: 'module', name: 'camera-view' });
      const offscreen = canvas.transferControlToOffscreen();
      worker.onmessage = (ev) => onReport(ev.data);
      worker.onerror = (ev) => { view.status = { type: 'status', state: `camera worker: ${ev.message || 'error'}` }; };
      worker.postMessage({ type: 'init', canvas: offscreen, url }, [offscreen]);
      const w = worker;
      control = (msg) => w.postMessage(msg, msg.buf ? [msg.buf] : []);
      view.offscreen = true;
    } catch (_) {
      if (worker) worker.terminate();
      worker = null;
    }
  }
  if (!worker) control = startPipeline(canvas, url, onReport);
  setInterval(watchdog, 500);
}

// ------------------------------------------------------------------ the worker
if (IN_WORKER) {
  let workerControl = null;
  self.onmessage = (ev) => {
    const m = ev.data;
    if (m && m.type === 'init') workerControl = startPipeline(m.canvas, m.url, (msg) => self.postMessage(msg));
    else if (m && workerControl) workerControl(m);
  };
}
