// The replay of a run's record (GET api/runs/{id}/record: its states a few times per mission
// second, its events and mode changes): pick a run in the bar over the map, scrub its mission time
// with the slider or play it at 0.5 to 20 times real time.  Each time shown draws that state on
// the map (drawLive, as the live stream does), in the run panel's values and mode, with the
// events up to then and the USV track so far.  While a replay is on, state.replay is set and the
// live stream leaves the view alone (runs.js applyState); "back to live" follows the live run
// again.  The camera view shows the frame recorded at or just before the time shown
// (replay_camera.js: fetched lazily, one at a time, the newest time wins), or says that the run
// has no camera frames.
import { $, esc, fmt } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { map } from './map.js';
import { reportError, showMessage } from './messages.js';
import { drawLive, resetLiveMap } from './live_map.js';
import { addEvents, clearEvents, drawTimeline, setMode, showLiveValues } from './live_panel.js';
import { applyState, followRun } from './runs.js';
import { replayCameraAt, startReplayCamera, stopReplayCamera } from './replay_camera.js';

const SPEEDS = [0.5, 1, 2, 5, 10, 20];
const TRACK_STEP_M = 1; // the replayed USV track keeps a point per metre moved, as the live one does

let rp = null; // the replay on: { id, rec, times, track (per state: [lat, lng] or null), ... }
let trackLine = null;
let playing = null; // { wall0, t0 } while playing
let knownRuns = '';

// The last state at or before mission time t (binary search over the record's times).
function indexAt(t) {
  const ts = rp.times;
  let lo = 0;
  let hi = ts.length - 1;
  if (hi < 0 || t <= ts[0]) return 0;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (ts[mid] <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

// The USV track's points (a point per TRACK_STEP_M moved) and, per state, how many of them it
// has drawn by then.
function buildTrack(states) {
  const pts = [];
  const upTo = new Int32Array(states.length);
  states.forEach((s, i) => {
    const u = s.usv;
    if (u && isFinite(u.x_m) && isFinite(u.y_m)) {
      const last = pts[pts.length - 1];
      if (!last || Math.hypot(last[0] - u.y_m, last[1] - u.x_m) > TRACK_STEP_M) pts.push([u.y_m, u.x_m]);
    }
    upTo[i] = pts.length;
  });
  return { pts, upTo };
}

function firstEventAfter(t) {
  const ev = rp.rec.events;
  let lo = 0;
  let hi = ev.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (Number(ev[mid].t_s) <= t) lo = mid + 1; else hi = mid;
  }
  return lo;
}

// Show the record at mission time t: the map, the values, the mode, the events so far.
export function showAt(t) {
  if (!rp) return;
  const tt = Math.max(0, Math.min(rp.duration, Number(t) || 0));
  rp.t = tt;
  const i = indexAt(tt);
  const s = { ...rp.rec.states[i], run_id: rp.id, status: rp.rec.status, events: [] };
  if (i !== rp.shown) {
    rp.shown = i;
    state.track = [];
    drawLive(s);
    const n = rp.track.upTo[i];
    if (n !== rp.trackShown) {
      rp.trackShown = n;
      trackLine.setLatLngs(rp.track.pts.slice(0, n));
    }
    showLiveValues(s);
    setMode(s.mode || 'UNKNOWN');
  }
  const k = firstEventAfter(tt);
  if (k < rp.eventsShown) {
    clearEvents();
    state.seenEvents = new Set();
    rp.eventsShown = Math.max(0, k - 400);
  }
  if (k > rp.eventsShown) {
    addEvents(rp.rec.events.slice(Math.max(rp.eventsShown, k - 400), k));
    rp.eventsShown = k;
  }
  replayCameraAt(tt);
  const slider = $('replay-time');
  if (Number(slider.value) !== tt && !rp.dragging) slider.value = String(tt);
  $('replay-t').textContent = `${fmt(tt, 1)} / ${fmt(rp.duration, 0, ' s')}`;
}

function speed() {
  const v = Number($('replay-speed').value);
  return SPEEDS.includes(v) ? v : 1;
}

function setPlaying(on) {
  if (on && rp && rp.t >= rp.duration) showAt(0);
  playing = on && rp ? { wall0: performance.now(), t0: rp.t } : null;
  $('replay-play').textContent = playing ? 'pause' : 'play';
  $('replay-play').setAttribute('aria-pressed', String(Boolean(playing)));
  if (playing) requestAnimationFrame(tick);
}

function tick(now) {
  if (!playing || !rp) return;
  const t = playing.t0 + (now - playing.wall0) / 1000 * speed();
  showAt(t);
  if (t >= rp.duration) { setPlaying(false); return; }
  requestAnimationFrame(tick);
}

// Start replaying run id (its record read from the server).
export async function startReplay(id) {
  let rec;
  try {
    rec = await api('GET', `api/runs/${encodeURIComponent(id)}/record`, { what: 'Reading the run\'s record' });
  } catch (err) { reportError(err); return false; }
  if (!rec || !Array.isArray(rec.states) || !rec.states.length) {
    showMessage(`Run ${id} has no recorded states to replay.`, 'warn');
    return false;
  }
  setPlaying(false);
  if (!rp) state.replayFrom = state.followId;
  state.replay = { id };
  resetLiveMap();
  clearEvents();
  state.seenEvents = new Set();
  if (!trackLine) {
    trackLine = L.polyline([], { color: '#1971c2', weight: 2, opacity: 0.6, interactive: false, pmIgnore: true,
      className: 'auslun-replay-track' });
  }
  trackLine.setLatLngs([]);
  map.addLayer(trackLine);
  rp = { id, rec, times: Float64Array.from(rec.states, (s) => Number(s.t_s) || 0), duration: rec.duration_s || 0,
    track: buildTrack(rec.states), t: 0, shown: -1, trackShown: -1, eventsShown: 0, dragging: false };
  const modes = (rec.modes || []).filter((m) => m && m.mode).map((m) => ({ t: Number(m.t) || 0, mode: m.mode }));
  if (!modes.length || modes[0].t > 0) modes.unshift({ t: 0, mode: 'IDLE' });
  state.modes = modes;
  state.tNow = rp.duration;
  drawTimeline();
  const slider = $('replay-time');
  slider.max = String(rp.duration);
  slider.value = '0';
  document.body.classList.add('replaying');
  $('replay-bar').dataset.on = 'true';
  for (const el of ['replay-time', 'replay-play', 'replay-speed', 'replay-exit']) $(el).disabled = false;
  $('replay-what').textContent = `replay: run ${id} (${rec.status})`;
  $('replay-run').value = id;
  startReplayCamera(id);
  showAt(0);
  return true;
}

// Leave the replay: the live run (or the one followed before) is followed again.
export function stopReplay() {
  if (!rp) return;
  setPlaying(false);
  rp = null;
  state.replay = null;
  stopReplayCamera();
  if (trackLine) trackLine.remove();
  document.body.classList.remove('replaying');
  $('replay-bar').dataset.on = 'false';
  for (const el of ['replay-time', 'replay-play', 'replay-speed', 'replay-exit']) $(el).disabled = true;
  $('replay-what').textContent = 'live';
  $('replay-t').textContent = '–';
  $('replay-run').value = '';
  resetLiveMap();
  clearEvents();
  state.seenEvents = new Set();
  state.track = [];
  state.modes = [];
  const back = (state.live && state.live.run_id) || state.replayFrom;
  state.followId = null;
  if (back) followRun(back);
  else drawTimeline();
  if (state.live) applyState(state.live);
}

// The runs a replay can pick: every run with an end (and the running one, up to now).
function fillRuns() {
  const runs = Array.isArray(state.runs) ? state.runs : [];
  const key = runs.map((r) => `${r.id}:${r.status}`).join(',');
  if (key === knownRuns) return;
  knownRuns = key;
  const sel = $('replay-run');
  const keep = sel.value;
  sel.innerHTML = '<option value="">(pick a run)</option>' + [...runs].reverse().map((r) => {
    const when = r.started_at ? new Date(r.started_at * 1000).toLocaleTimeString() : '';
    return `<option value="${esc(r.id)}">${esc(r.id)} · ${esc(r.mission_name || r.mission_id)} · seed ${esc(r.seed ?? '–')}`
      + ` · ${esc(r.status)}${when ? ' · ' + esc(when) : ''}</option>`;
  }).join('');
  sel.value = keep;
}

export function initReplay() {
  const speedSel = $('replay-speed');
  speedSel.innerHTML = SPEEDS.map((v) => `<option value="${v}"${v === 1 ? ' selected' : ''}>${v}×</option>`).join('');
  const slider = $('replay-time');
  slider.addEventListener('input', () => {
    if (playing) playing = { wall0: performance.now(), t0: Number(slider.value) };
    showAt(Number(slider.value));
  });
  slider.addEventListener('pointerdown', () => { if (rp) rp.dragging = true; });
  slider.addEventListener('pointerup', () => { if (rp) rp.dragging = false; });
  speedSel.addEventListener('change', () => { if (playing && rp) playing = { wall0: performance.now(), t0: rp.t }; });
  $('replay-play').addEventListener('click', () => setPlaying(!playing));
  $('replay-exit').addEventListener('click', stopReplay);
  const sel = $('replay-run');
  sel.addEventListener('focus', fillRuns);
  sel.addEventListener('pointerdown', fillRuns);
  sel.addEventListener('change', () => { if (sel.value) startReplay(sel.value); else stopReplay(); });
  setInterval(fillRuns, 2000);
  fillRuns();
}
