// Liveness: how old what the console shows is, and what it does when it gets old.
//
// Every state message is stamped on arrival (the page's own clock: the server's may differ).
// Past STALE_MS without one (the stream closed, or open but silent: the server sends at least
// one a second), the run panel turns grey, a banner says since when nothing came, and the server
// alarm is raised; the vehicle's MAVLink link (the state's `link.ok`) and its video stream (the
// health's `vehicle.video.state`) raise their own alarms.  The alarms must be acknowledged
// (alarms.js).
import { $, ageText } from './util.js';
import { state } from './state.js';
import { raiseAlarm, resolveAlarm } from './alarms.js';

export const STALE_MS = 2000;
const TICK_MS = 250;
let lastAt = null; // performance.now() of the last state message

export function noteState() {
  lastAt = performance.now();
  state.everLive = true;
}

// Seconds since the last state message (Infinity before the first).
export function stateAgeS() {
  return lastAt === null ? Infinity : (performance.now() - lastAt) / 1000;
}

export function isStale() {
  return state.everLive && (!state.wsOpen || stateAgeS() * 1000 > STALE_MS);
}

function tick() {
  const age = stateAgeS();
  const stale = isStale();
  $('runpanel').classList.toggle('stale', stale);
  $('mode').classList.toggle('stale', stale);
  const cam = document.getElementById('camera-view');
  if (cam) cam.classList.toggle('stale', stale);
  const banner = $('stale-banner');
  if (stale) {
    const why = state.wsOpen ? 'the server sends nothing' : 'no connection to the server';
    banner.textContent = `STALE: last update ${ageText(age)} ago (${why}). The run panel shows the last known values.`;
    banner.hidden = false;
    raiseAlarm('server', 'Server link lost: the display is not live');
  } else {
    banner.hidden = true;
    if (state.everLive) resolveAlarm('server');
  }
  $('live-age').textContent = isFinite(age) ? `${ageText(age)} ago` : '–';
  const link = !stale && state.live && state.live.status === 'running' ? state.live.link : null;
  if (link && link.ok === false) raiseAlarm('mavlink', 'MAVLink link to the UAV lost: pod held, estimates predicted');
  else if (link && link.ok) resolveAlarm('mavlink');
  const video = state.health && state.health.vehicle ? state.health.vehicle.video : null;
  if (video && video.state !== 'streaming') raiseAlarm('video', `Video link ${video.state}${video.last_error ? ': ' + video.last_error : ''}`);
  else if (video) resolveAlarm('video');
}

export function initLiveness() {
  setInterval(tick, TICK_MS);
}
