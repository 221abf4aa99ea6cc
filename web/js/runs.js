// The followed run: start, abort, recovery test; its record and event history from the REST
// API; the live state from the stream (mode, timeline, values, map); polling while the stream
// is down.
import { $, fmt } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { clearMessage, markFields, reportError, showMessage } from './messages.js';
import { saveMission } from './missions.js';
import { loadMissionIntoEditor } from './mission_form.js';
import { polygonVertices } from './map.js';
import { addEvents, clearEvents, drawTimeline, requestTimeline, setMode, showLiveValues } from './live_panel.js';
import { drawLive, resetLiveMap } from './live_map.js';
import { isStale } from './liveness.js';
import { initRunList, refreshRuns, showRunSummary } from './run_list.js';
import { onRoleChange, READ_ONLY } from './role.js';

function activeRunId() {
  if (state.live && state.live.run_id && state.live.status === 'running') return state.live.run_id;
  if (state.followId && !state.finalRun) return state.followId;
  return state.followId || (state.live && state.live.run_id) || null;
}

function resetRunView() {
  state.modes = [];
  state.tNow = 0;
  state.finalRun = null;
  state.seenEvents = new Set();
  state.track = [];
  clearEvents();
  resetLiveMap();
  drawTimeline();
}

export function followRun(id) {
  if (!id || id === state.followId) return;
  state.followId = id;
  resetRunView();
  $('dl-telemetry').href = `api/runs/${encodeURIComponent(id)}/telemetry.csv`;
  $('dl-events').href = `api/runs/${encodeURIComponent(id)}/events.jsonl`;
  fetchRun(id);
  fetchEventHistory(id);
  fetchTrack(id);
}

// The USV's track so far, from the run's telemetry (one row per mission second): a console
// opened mid-run, or reloaded, draws the whole track, not only what the stream brings next.
async function fetchTrack(id) {
  try {
    const text = await api('GET', `api/runs/${encodeURIComponent(id)}/telemetry.csv`, { what: 'Reading the telemetry' });
    if (id !== state.followId || typeof text !== 'string') return;
    const lines = text.trim().split('\n');
    const head = (lines.shift() || '').split(',');
    const ix = head.indexOf('usv_x_m');
    const iy = head.indexOf('usv_y_m');
    if (ix < 0 || iy < 0) return;
    const past = [];
    for (const line of lines) {
      const c = line.split(',');
      const x = Number(c[ix]);
      const y = Number(c[iy]);
      if (c[ix] !== '' && c[iy] !== '' && isFinite(x) && isFinite(y)) past.push([y, x]);
    }
    state.track.splice(0, 0, ...past);
  } catch (err) { reportError(err); }
}

// A console opened mid-run (or after it) gets the events it missed from the run's log.
async function fetchEventHistory(id) {
  try {
    const text = await api('GET', `api/runs/${encodeURIComponent(id)}/events.jsonl`, { what: 'Reading the event log' });
    if (id !== state.followId || typeof text !== 'string') return;
    const events = [];
    for (const line of text.split('\n')) {
      if (!line.trim()) continue;
      try { events.push(JSON.parse(line)); } catch (_) { /* a partial last line */ }
    }
    const known = [...state.seenEvents];
    state.seenEvents = new Set();
    clearEvents();
    addEvents(events.slice(-400));
    // events the stream delivered meanwhile stay in the set (and on top of the list)
    const more = known.filter((k) => !state.seenEvents.has(k)).map((k) => {
      const [t, kind, ...reason] = k.split('|');
      return { t_s: Number(t), kind, reason: reason.join('|') };
    });
    addEvents(more);
  } catch (err) { reportError(err); }
}

async function fetchRun(id) {
  try {
    const run = await api('GET', `api/runs/${encodeURIComponent(id)}`, { what: 'Reading the run' });
    if (id !== state.followId) return run;
    applyRunRecord(run);
    return run;
  } catch (err) { reportError(err); return null; }
}

function applyRunRecord(run) {
  if (Array.isArray(run.modes) && run.modes.length) {
    const modes = run.modes.filter((m) => m && m.mode).map((m) => ({ t: Number(m.t) || 0, mode: m.mode }));
    if (!modes.length || modes[0].t > 0) modes.unshift({ t: 0, mode: 'IDLE' });
    // keep what the stream added after the record's last transition
    const lastT = modes[modes.length - 1].t;
    for (const m of state.modes) if (m.t > lastT && m.mode !== modes[modes.length - 1].mode) modes.push(m);
    state.modes = modes;
  }
  if (run.snapshot && typeof run.snapshot.t_s === 'number') state.tNow = Math.max(state.tNow, run.snapshot.t_s);
  if (typeof run.seed === 'number') state.followSeed = run.seed;
  if (run.status && run.status !== 'running') {
    state.finalRun = run;
    setMode(run.mode || 'UNKNOWN', run.status);
    showRunSummary(run);
  } else if (run.mode && !state.wsOpen) {
    setMode(run.mode, run.status);
  }
  updateRunInfo(run.status);
  updateControls();
  drawTimeline();
}

function updateRunInfo(status) {
  const id = state.followId;
  const st = status || (state.finalRun && state.finalRun.status) || (state.live && state.live.status) || '';
  const outcome = state.finalRun && state.finalRun.outcome ? ` · outcome ${state.finalRun.outcome}` : '';
  const seed = typeof state.followSeed === 'number' ? ` · seed ${state.followSeed}` : '';
  $('run-info').textContent = id ? `run ${id}${seed} · ${st}${outcome} · t = ${fmt(state.tNow, 1, ' s')}` : 'no run';
}

// The mode label: the live mode while running; afterwards the run's final mode.
function followMode(s) {
  if (s.status === 'running' && s.mode) {
    state.finalRun = null;
    if (state.shownMode !== s.mode) clearMessage('action'); // an action's refusal is about the mode it was made in
    setMode(s.mode, 'running');
    const last = state.modes[state.modes.length - 1];
    if (!last) state.modes.push({ t: 0, mode: 'IDLE' });
    if (!last || last.mode !== s.mode) state.modes.push({ t: s.t_s || 0, mode: s.mode });
  } else if (s.mode && s.mode !== 'IDLE') {
    setMode(s.mode, s.status);
  } else if (state.finalRun) {
    setMode(state.finalRun.mode, state.finalRun.status);
  } else if (!state.followId) {
    setMode(s.mode || 'IDLE');
  }
}

// One message of the state stream.
export function applyState(s) {
  if (state.replay) { state.live = s; return; } // a replay is shown: the live state waits (replay.js)
  const prev = state.live;
  state.live = s;
  if (s.run_id && s.run_id !== state.followId) followRun(s.run_id);
  const sameRun = s.run_id && s.run_id === state.followId;
  if (sameRun && typeof s.t_s === 'number') state.tNow = Math.max(s.t_s, sameRun ? state.tNow : 0);
  followMode(s);
  if (s.status !== 'running' && state.followId && !state.finalRun) {
    // the run ended (or the stream no longer carries it): read its final record, at most once a second
    const now = Date.now();
    if (!state.lastFinalFetch || now - state.lastFinalFetch > 1000 || (prev && prev.status === 'running')) {
      state.lastFinalFetch = now;
      fetchRun(state.followId);
      refreshRuns();
    }
  }
  if ((prev && prev.status) !== s.status) updateControls();
  showLiveValues(s);
  if (sameRun || !s.run_id) addEvents(s.events);
  drawLive(s);
  updateRunInfo(s.status === 'running' ? 'running' : undefined);
  requestTimeline();
}

// ------------------------------------------------------------------ controls
function readScenario() {
  const scRaw = $('scenario').value.trim();
  if (!scRaw) return { scenario: undefined };
  let scenario;
  try { scenario = JSON.parse(scRaw); } catch (e) {
    return { error: `Not started: scenario: not valid JSON (${e.message})` };
  }
  if (!scenario || typeof scenario !== 'object' || Array.isArray(scenario)) {
    return { error: 'Not started: scenario: expected a JSON object' };
  }
  return { scenario };
}

async function startRun() {
  const seedRaw = $('seed').value.trim();
  const seed = seedRaw === '' ? 1 : Number(seedRaw);
  if (!Number.isInteger(seed)) {
    markFields(['seed']);
    showMessage(`Not started: seed: expected an integer, got ${seedRaw}`, 'error');
    return;
  }
  const { scenario, error } = readScenario();
  if (error) {
    $('scenario').classList.add('invalid');
    showMessage(error, 'error');
    return;
  }
  if (!state.missionId || state.dirty) {
    showMessage(state.missionId ? 'Saving the changed mission before the start…' : 'Saving the mission before the start…', 'info');
    if (!(await saveMission())) return; // saveMission has shown why
  }
  const body = { mission_id: state.missionId, seed };
  if (scenario) body.scenario = scenario;
  try {
    const run = await api('POST', 'api/runs', { body, auth: true, what: 'Starting the run' });
    state.followId = null;
    state.followSeed = seed;
    followRun(run.id);
    setMode(run.mode || 'IDLE', 'running');
    refreshRuns();
    showMessage(`Run ${run.id} started (mission ${state.missionId}, seed ${seed}).`, 'ok');
  } catch (err) {
    reportError(err);
    if (err.status === 409) {
      const m = /active:\s*([A-Za-z0-9_-]+)/.exec(err.message);
      if (m) followRun(m[1]);
    }
  }
}

// Abort asks first, and says what the vehicles will do.
function askAbort() {
  const id = activeRunId();
  if (!id || !runIsRunning()) { showMessage('Abort refused: there is no running run to abort.', 'error'); return; }
  const usv = state.live && state.live.navigation
    ? 'The USV is sent no further steering: it keeps its last command until that times out on board, then stops.'
    : 'The USV is not being steered yet: it stays where it is.';
  $('abort-text').textContent = `Run ${id} ends at once (mode Aborted); the camera pod stops where it points. ${usv} `
    + 'The run cannot be resumed: a new run starts the search again.';
  const dlg = $('abort-dialog');
  dlg.returnValue = '';
  dlg.showModal();
}

async function abortRun() {
  const id = activeRunId();
  if (!id) { showMessage('Abort refused: there is no run to abort.', 'error'); return; }
  try {
    const res = await api('POST', `api/runs/${encodeURIComponent(id)}/abort`, { auth: true, what: 'Aborting the run' });
    showMessage(`Abort sent to run ${id}.`, 'ok');
    if (res && res.mode === 'ABORTED') setMode('ABORTED', 'aborted');
    followRun(id);
    setTimeout(() => fetchRun(id), 300);
  } catch (err) { reportError(err); }
}

async function recoveryTest() {
  const id = activeRunId();
  if (!id) { showMessage('Recovery test refused: there is no active run (start one first).', 'error'); return; }
  const raw = $('recovery-duration').value.trim();
  const duration = Number(raw);
  if (raw === '' || !isFinite(duration) || duration <= 0) {
    markFields(['duration_s']);
    showMessage(`Recovery test not sent: duration_s: expected a number > 0, got "${raw}"`, 'error');
    return;
  }
  try {
    await api('POST', `api/runs/${encodeURIComponent(id)}/recovery-test`, {
      body: { duration_s: duration }, auth: true, what: 'Recovery test',
    });
    showMessage(`Recovery test accepted: forced USV visual loss of ${duration} s on run ${id}.`, 'ok');
  } catch (err) { reportError(err); }
}

async function takePod() {
  try {
    const res = await api('POST', 'api/vehicle/pod/take-control', { auth: true, what: 'Taking the gimbal back' });
    showMessage(res.sent ? 'Taking the gimbal back: sent; the alarm clears when the gimbal manager names us.'
      : 'The gimbal is ours already: nothing sent.', 'ok');
  } catch (err) { reportError(err); }
}

function runIsRunning() {
  const s = state.live;
  if (s && s.run_id && s.run_id === state.followId) return s.status === 'running';
  return Boolean(state.followId && !state.finalRun && state.live && state.live.status === 'running');
}

// The run buttons are enabled only when their action is possible, and a line says why not.
// They never move: their row has a fixed place whatever the panel shows.
export function updateControls() {
  const stale = isStale();
  const running = !stale && state.live && state.live.status === 'running';
  const mode = state.live && state.live.mode;
  const polygonOk = polygonVertices().length >= 3;
  let why = '';
  const startOk = !stale && !running && state.tokenOk && polygonOk;
  if (stale) why = 'The server is not answering: controls are off until it is back.';
  else if (state.role === 'viewer') why = `${READ_ONLY}: commands need the operator token.`;
  else if (!state.tokenOk) why = 'Enter the operator token (top right) to start or control runs.';
  else if (running) why = mode === 'GUIDE' ? '' : 'The USV recovery test is possible while guiding the USV.';
  else if (!polygonOk) why = 'Draw or load a search polygon to start a run.';
  $('start').disabled = !startOk;
  $('abort').disabled = !(running && state.tokenOk);
  $('recovery-test').disabled = !(running && state.tokenOk && mode === 'GUIDE');
  $('mission-delete').disabled = !state.missionId || state.role === 'viewer';
  const el = $('controls-why');
  const text = why || '\u00a0';
  if (el.textContent !== text) el.textContent = text;
}

// After a reload or a reconnection: the run the server has (the running one, else the last),
// its status as the server says it (interrupted included), its mission in the editor and its seed.
export async function restoreLastRun() {
  if (state.restoring) return;
  state.restoring = true;
  try {
    const runs = await refreshRuns();
    if (!runs || !runs.length) return;
    const run = runs.filter((r) => r.status === 'running').pop() || runs[runs.length - 1];
    if (run.id !== state.followId) {
      state.followId = null;
      followRun(run.id);
    } else {
      state.finalRun = null;
      fetchRun(run.id);
    }
    if (typeof run.seed === 'number') {
      state.followSeed = run.seed;
      $('seed').value = String(run.seed);
    }
    if (!state.dirty && run.mission_id && run.mission_id !== state.missionId) {
      try {
        const rec = await api('GET', `api/missions/${encodeURIComponent(run.mission_id)}`, { what: 'Loading the run\'s mission' });
        if (!state.dirty) loadMissionIntoEditor(rec.mission, { id: rec.id });
      } catch (err) { reportError(err); }
    }
  } finally {
    state.restoring = false;
    updateControls();
  }
}

// The run buttons, and (without the stream) a poll of the followed run so the mode stays right.
export function initRuns() {
  initRunList((id) => { if (id !== state.followId) { state.followId = null; followRun(id); } });
  $('start').addEventListener('click', startRun);
  $('abort').addEventListener('click', askAbort);
  $('abort-dialog').addEventListener('close', () => {
    if ($('abort-dialog').returnValue === 'abort') abortRun();
  });
  $('recovery-test').addEventListener('click', recoveryTest);
  $('take-pod').addEventListener('click', takePod);
  onRoleChange(updateControls);
  window.addEventListener('resize', drawTimeline);
  setInterval(() => {
    if (!state.wsOpen && state.followId && !state.finalRun) fetchRun(state.followId);
  }, 1000);
  setInterval(updateControls, 500);
}

// Follow the run that is active when the console opens, else the last one (its mission and seed).
export async function followActiveRun() {
  await restoreLastRun();
}
