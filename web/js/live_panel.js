// The run panel's live view: the mode badge, the timeline of mode bands (colours from the
// served config), the event log and the live values (times, pod, estimates, link).
import { $, esc, fmt } from './util.js';
import { state } from './state.js';
import { isMode, modeColour } from './config.js';

export function setMode(mode) {
  const el = $('mode');
  const m = mode || 'UNKNOWN';
  if (el.textContent !== m) el.textContent = m;
  el.className = `mode mode-${isMode(m) ? m : 'UNKNOWN'}`;
  el.style.background = modeColour(m);
  $('recovery-test').classList.toggle('inactive', m !== 'GUIDE');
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
    const label = modes[i].mode;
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
  legend.innerHTML = seen.map((m) => `<span><i style="background:${modeColour(m)}"></i>${esc(m)}</span>`).join('');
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
// The target's moving probability (its stationary + constant-velocity IMM) in plain words;
// '' for a one-model track (null), such as the USV.
export function movingText(p) {
  if (typeof p !== 'number' || !isFinite(p)) return '';
  return p >= 0.5 ? `moving (p ${fmt(p, 2)})` : `still (p ${fmt(p, 2)} moving)`;
}

// truth is in the state of a simulated run only: the estimate error is shown when it is known
function estimateText(e, truthXY) {
  if (!e) return '–';
  const ell = Array.isArray(e.ellipse_m) ? `, 1σ ellipse ${fmt(e.ellipse_m[0], 1)} × ${fmt(e.ellipse_m[1], 1)} m @ ${fmt(e.ellipse_angle_deg, 0)}°` : '';
  const err = Array.isArray(truthXY) && truthXY.length >= 2
    ? `, error ${fmt(Math.hypot(e.x_m - truthXY[0], e.y_m - truthXY[1]), 2)} m (sim truth)` : '';
  const speed = Math.hypot(e.vx_m_s || 0, e.vy_m_s || 0);
  const vel = isFinite(speed) && e.velocity_sigma_m_s != null
    ? `, ${fmt(speed, 2)} ± ${fmt(e.velocity_sigma_m_s, 2)} m/s` : '';
  const moving = movingText(e.moving_probability);
  const mov = moving ? ` · ${moving}` : '';
  const pred = e.predicted ? ' · predicted (out of view)' : '';
  return `(${fmt(e.x_m)}, ${fmt(e.y_m)}) m, σ ${fmt(e.sigma_xy_m, 2)} m${vel}${err}${ell}${mov}${pred}`;
}

export function showLiveValues(s) {
  $('live-t').textContent = fmt(s.t_s, 1, ' s');
  const prog = typeof s.plan_progress === 'number' ? Math.max(0, Math.min(1, s.plan_progress)) : 0;
  $('live-progress').value = prog;
  $('live-progress-txt').textContent = typeof s.plan_progress === 'number' ? `${(100 * prog).toFixed(0)} %` : '';
  $('live-pod').textContent = s.pod ? `${fmt(s.pod.pitch_deg, 2)}° / ${fmt(s.pod.yaw_deg, 2)}° / ${fmt(s.pod.hfov_deg, 2)}°` : '–';
  const truth = s.truth || {};
  $('live-target').textContent = estimateText(s.target, truth.target_xy_m);
  $('live-usv').textContent = estimateText(s.usv, truth.usv_xy_m);
  $('live-distance').textContent = fmt(s.usv_target_distance_m, 1, ' m');
  const n = s.navigation;
  const icpt = n && Array.isArray(n.intercept_xy_m)
    ? `; intercept (${fmt(n.intercept_xy_m[0])}, ${fmt(n.intercept_xy_m[1])}) m in ${fmt(n.time_to_go_s, 0)} s, σ ${fmt(n.intercept_sigma_m, 1)} m`
    : '';
  $('live-nav').textContent = n
    ? `heading ${fmt(n.heading_deg, 1)}° ± ${fmt(n.heading_sigma_deg, 1)}°, ${fmt(n.distance_m, 1)} m${icpt}`
    : '–';
  // a MAVLink run says whether the UAV link is alive and how many frames it has stepped on
  $('live-link').textContent = s.link
    ? `MAVLink ${s.link.ok === false ? 'LOST (pod held, estimates stale)' : 'alive'} · ${s.link.frames} frames`
    : (s.run_id ? 'embedded simulator' : '–');
  $('live-link').classList.toggle('invalid', Boolean(s.link && s.link.ok === false));
  // another controller on our pod (MAVLink runs): an alarm until it is ours again
  const fault = s.link ? s.link.pod_fault : null;
  $('live-pod-control').textContent = s.link ? (fault ? `ALARM: ${fault} (mission held)` : 'ours') : '–';
  $('live-pod-control').classList.toggle('invalid', Boolean(fault));
  $('take-pod').classList.toggle('inactive', !(fault && fault.startsWith('gimbal control taken')));
}
