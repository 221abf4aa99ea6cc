// The run panel's live view: the mode badge, the timeline of mode bands (colours from the
// served config), the event log and the live values (times, pod, estimates, link).
import { $, ageText, esc, fmt } from './util.js';
import { bearingText } from './compass.js';
import { state } from './state.js';
import { isMode, modeColour, modeDescription, modeLabel } from './config.js';

const RUN_STATUS_WORDS = {
  interrupted: 'INTERRUPTED: the server stopped during the run',
  aborted: 'aborted by the operator',
  completed: 'finished',
};

// The mode box: the mode in plain words (its name in the tooltip), and under it what the system
// does, or, once the run is over, how it ended.  An interrupted run is shown as such, greyed,
// never with its last mode as if it were live.
export function setMode(mode, status) {
  const el = $('mode');
  const m = mode || 'UNKNOWN';
  const interrupted = status === 'interrupted';
  const text = interrupted ? 'Interrupted' : modeLabel(m);
  if (el.textContent !== text) el.textContent = text;
  el.dataset.mode = m;
  el.dataset.status = status || '';
  el.title = `mode ${m}${modeDescription(m) ? ': ' + modeDescription(m) : ''}`;
  el.className = `mode mode-${isMode(m) ? m : 'UNKNOWN'}${interrupted ? ' interrupted' : ''}`;
  el.style.background = interrupted ? '#6b7280' : modeColour(m);
  const detail = status && RUN_STATUS_WORDS[status]
    ? `${RUN_STATUS_WORDS[status]}${interrupted ? ` (last mode: ${modeLabel(m)})` : ''}`
    : modeDescription(m);
  $('mode-detail').textContent = detail || '\u00a0';
  state.shownMode = m;
}

// ------------------------------------------------------------------ timeline
export function drawTimeline() {
  const cv = $('timeline');
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(50, Math.round(cv.clientWidth * dpr));
  const h = Math.max(20, Math.round(cv.clientHeight * dpr));
  if (cv.width !== w) cv.width = w;
  if (cv.height !== h) cv.height = h;
  const ctx = cv.getContext('2d');
  ctx.clearRect(0, 0, w, h);
  const modes = state.modes;
  const legend = $('timeline-legend');
  if (!modes.length) { legend.textContent = ''; return; }
  const lastT = modes[modes.length - 1].t;
  let tEnd = Math.max(state.tNow, lastT, 1e-6);
  // the current (or final) mode always gets a visible band
  if (tEnd - lastT < 0.03 * tEnd) tEnd = lastT + Math.max(0.03 * lastT, 0.5);
  ctx.font = `${11 * dpr}px sans-serif`;
  ctx.textBaseline = 'middle';
  for (let i = 0; i < modes.length; i++) {
    const t0 = modes[i].t;
    const t1 = i + 1 < modes.length ? modes[i + 1].t : tEnd;
    const x0 = Math.floor(w * t0 / tEnd);
    const x1 = Math.max(x0 + 1, Math.ceil(w * t1 / tEnd));
    ctx.fillStyle = modeColour(modes[i].mode);
    ctx.fillRect(x0, 0, x1 - x0, h - 12 * dpr);
    const label = modeLabel(modes[i].mode);
    if (ctx.measureText(label).width + 6 * dpr < x1 - x0) {
      ctx.fillStyle = '#fff';
      ctx.fillText(label, x0 + 3 * dpr, (h - 12 * dpr) / 2);
    }
  }
  ctx.fillStyle = '#555';
  ctx.textBaseline = 'bottom';
  ctx.fillText('0 s', 2, h);
  const endTxt = `${tEnd.toFixed(0)} s`;
  ctx.fillText(endTxt, w - ctx.measureText(endTxt).width - 2, h);
  const seen = [...new Set(modes.map((m) => m.mode))];
  legend.innerHTML = seen.map((m) => `<span title="${esc(m)}"><i style="background:${modeColour(m)}"></i>${esc(modeLabel(m))}</span>`).join('');
}

let timelinePending = false;

// Redraw the timeline at the next frame (at most once per frame).
export function requestTimeline() {
  if (timelinePending) return;
  timelinePending = true;
  requestAnimationFrame(() => { timelinePending = false; drawTimeline(); });
}

// ------------------------------------------------------------------ events
export function clearEvents() { $('events').innerHTML = ''; }

export function addEvents(events) {
  const list = $('events');
  for (const e of events || []) {
    const key = `${e.t_s}|${e.kind}|${e.reason}`;
    if (state.seenEvents.has(key)) continue;
    state.seenEvents.add(key);
    const li = document.createElement('li');
    li.className = `kind-${String(e.kind).replace(/[^A-Za-z0-9_-]/g, '')}`;
    li.innerHTML = `<span class="t">${esc(fmt(Number(e.t_s), 1, ' s'))}</span><span class="k">${esc(e.kind)}</span>${esc(e.reason ?? '')}`;
    list.prepend(li);
  }
  while (list.children.length > 500) list.lastChild.remove();
}

// ------------------------------------------------------------------ live values
// The target's moving probability (its IMM of a still and moving vessel) in plain words;
// '' for a one-model track (null), such as the USV.
export function movingText(p) {
  if (typeof p !== 'number' || !isFinite(p)) return '';
  return p >= 0.5 ? `moving (${Math.round(100 * p)} % sure)` : `still (${Math.round(100 * (1 - p))} % sure)`;
}

// An estimate for an operator: where (local metres), how sure, its course and speed as a compass
// bearing, how old its last measurement is; its error against the simulator's truth where known.
function estimateText(e, truthXY) {
  if (!e) return 'not yet found';
  const speed = Math.hypot(e.vx_m_s || 0, e.vy_m_s || 0);
  const course = Math.atan2(e.vy_m_s || 0, e.vx_m_s || 0) * 180 / Math.PI;
  const moving = movingText(e.moving_probability);
  const vel = speed >= 0.05 ? `, going ${bearingText(course)} at ${fmt(speed, 1)} m/s` : '';
  const err = Array.isArray(truthXY) && truthXY.length >= 2
    ? ` · off by ${fmt(Math.hypot(e.x_m - truthXY[0], e.y_m - truthXY[1]), 1)} m (simulator truth)` : '';
  const age = typeof e.age_s === 'number'
    ? ` · measured ${ageText(e.age_s)} ago${e.predicted ? ', predicted since' : ''}` : (e.predicted ? ' · predicted' : '');
  return `(${fmt(e.x_m, 0)}, ${fmt(e.y_m, 0)}) m ± ${fmt(e.sigma_xy_m, 1)} m${vel}${moving ? ' · ' + moving : ''}${age}${err}`;
}

export function showLiveValues(s) {
  $('live-t').textContent = fmt(s.t_s, 1, ' s');
  const prog = typeof s.plan_progress === 'number' ? Math.max(0, Math.min(1, s.plan_progress)) : 0;
  $('live-progress').value = prog;
  $('live-progress-txt').textContent = typeof s.plan_progress === 'number' ? `${(100 * prog).toFixed(0)} %` : '';
  const pod = s.pod;
  $('live-pod').textContent = pod
    ? `looking ${fmt(Math.abs(pod.pitch_deg), 1)}° ${pod.pitch_deg >= 0 ? 'down' : 'up'}, ${fmt(Math.abs(pod.yaw_deg), 1)}° `
      + `${pod.yaw_deg >= 0 ? 'left' : 'right'} of the UAV's nose (body-relative) · view ${fmt(pod.hfov_deg, 1)}° wide`
    : '–';
  const att = s.uav_attitude;
  $('live-uav').textContent = att
    ? `heading ${bearingText(att.yaw_deg)}, roll ${fmt(att.roll_deg, 1)}°, pitch ${fmt(att.pitch_deg, 1)}°` : '–';
  const truth = s.truth || {};
  $('live-target').textContent = estimateText(s.target, truth.target_xy_m);
  $('live-usv').textContent = estimateText(s.usv, truth.usv_xy_m);
  $('live-distance').textContent = fmt(s.usv_target_distance_m, 0, ' m');
  const n = s.navigation;
  const icpt = n && Array.isArray(n.intercept_xy_m)
    ? `; meets the target at (${fmt(n.intercept_xy_m[0], 0)}, ${fmt(n.intercept_xy_m[1], 0)}) m in ${fmt(n.time_to_go_s, 0)} s`
      + ` ± ${fmt(n.intercept_sigma_m, 0)} m`
    : '';
  $('live-nav').textContent = n
    ? `steer ${bearingText(n.heading_deg)} ± ${fmt(n.heading_sigma_deg, 1)}°, ${fmt(n.distance_m, 0)} m to go${icpt}`
    : '–';
  // a MAVLink run says whether the UAV link is alive and how many frames it has stepped on
  $('live-link').textContent = s.link
    ? `MAVLink ${s.link.ok === false ? 'LOST (pod held, estimates predicted)' : 'alive'} · ${s.link.frames} frames`
    : (s.run_id ? 'embedded simulator' : '–');
  $('live-link').classList.toggle('invalid', Boolean(s.link && s.link.ok === false));
  // another controller on our pod (MAVLink runs): an alarm until it is ours again
  const fault = s.link ? s.link.pod_fault : null;
  $('live-pod-control').textContent = s.link ? (fault ? `ALARM: ${fault} (mission held)` : 'ours') : '–';
  $('live-pod-control').classList.toggle('invalid', Boolean(fault));
  $('take-pod').disabled = !(fault && fault.startsWith('gimbal control taken')) || state.role === 'viewer';
}
