// The replay's camera view: the frame the server recorded of the run at or just before the replay
// time (GET api/runs/{id}/frames: the index, their mission times; GET api/runs/{id}/frames/{t_s}:
// one frame, the packed message of /ws/video), drawn by the camera view's own pipeline with its
// boxes and overlays and labelled as a recorded frame (camera_view.js drawRecordedFrame).
//
// Scrubbing stays fast whatever the frames cost: the index is read once when the replay starts;
// each time shown only looks up the frame of that time (a binary search); frames are fetched
// lazily, one request in flight, and when it comes back the newest time asked for wins (a frame
// no longer wanted is kept in the cache, not drawn); the last CACHE_FRAMES fetched are kept, so
// scrubbing back and forth over a few frames fetches nothing.  Before the run's first frame, or
// for a run recorded without frames (--record-video-fps 0, or a MAVLink link without video), the
// view says so instead of showing an image.
import { api } from './api.js';
import { drawRecordedFrame, setCameraReplay, showCameraNote } from './camera_view.js';

const CACHE_FRAMES = 8;

let rc = null; // { id, times (Float64Array) or null until read, want (t), wanted, shown, inflight (indices), cache }

// The last frame at or before mission time t (-1: none).
function frameAt(times, t) {
  let lo = 0;
  let hi = times.length - 1;
  if (hi < 0 || t < times[0]) return -1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function remember(me, i, buf) {
  me.cache.delete(i);
  me.cache.set(i, buf);
  while (me.cache.size > CACHE_FRAMES) me.cache.delete(me.cache.keys().next().value);
}

function show(me, i, buf) {
  me.shown = i;
  showCameraNote('');
  drawRecordedFrame(buf.slice(0), { index: i, t_s: me.times[i], asked_t: me.want });
}

// Show the wanted frame: from the cache, or fetched (one request at a time).
function pump(me) {
  if (rc !== me || me.inflight >= 0 || me.wanted < 0 || me.wanted === me.shown) return;
  const i = me.wanted;
  const cached = me.cache.get(i);
  if (cached) {
    remember(me, i, cached);
    show(me, i, cached);
    return;
  }
  me.inflight = i;
  const t = me.times[i];
  fetch(`api/runs/${encodeURIComponent(me.id)}/frames/${encodeURIComponent(String(t))}`)
    .then((r) => (r.ok ? r.arrayBuffer() : r.text().then((text) => { throw new Error(`HTTP ${r.status} ${text}`); })))
    .then((buf) => {
      me.inflight = -1;
      if (rc !== me) return;
      remember(me, i, buf);
      if (me.wanted === i) show(me, i, buf);
      pump(me);
    })
    .catch((err) => {
      me.inflight = -1;
      if (rc !== me) return;
      if (me.wanted === i) {
        me.shown = i; // not asked again until another frame is wanted
        showCameraNote(`the camera frame at t = ${t.toFixed(2)} s cannot be read (${err.message || err})`, true);
      }
      pump(me);
    });
}

// The camera view at replay time t (called with every time the replay shows: cheap).
export function replayCameraAt(t) {
  const me = rc;
  if (!me) return;
  me.want = t;
  if (!me.times || !me.times.length) return;
  const i = frameAt(me.times, t);
  if (i < 0) {
    if (me.wanted !== -1 || me.shown !== -1) {
      me.wanted = -1;
      me.shown = -1;
      showCameraNote(`no camera frame recorded before t = ${me.times[0].toFixed(2)} s`, true);
    }
    return;
  }
  me.wanted = i;
  pump(me);
}

// The replay of run id takes the camera view: its frame index is read, then frames as asked.
export async function startReplayCamera(id) {
  const me = { id, times: null, want: 0, wanted: -2, shown: -2, inflight: -1, cache: new Map() };
  rc = me;
  setCameraReplay(true);
  showCameraNote('reading the run\'s camera frames…', true);
  let index;
  try {
    index = await api('GET', `api/runs/${encodeURIComponent(id)}/frames`, { what: 'Reading the run\'s camera frames' });
  } catch (err) {
    if (rc === me) showCameraNote(`the run's camera frames cannot be read (${err.message || err})`, true);
    return;
  }
  if (rc !== me) return;
  me.times = Float64Array.from(Array.isArray(index && index.t_s) ? index.t_s : [], Number);
  if (!me.times.length) {
    showCameraNote('no camera frames recorded for this run', true);
    return;
  }
  replayCameraAt(me.want);
}

// The replay is left: the camera view goes back to the live stream.
export function stopReplayCamera() {
  if (!rc) return;
  rc = null;
  setCameraReplay(false);
}
