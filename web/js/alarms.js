// Alarms an operator must acknowledge: a link lost (the server, the vehicle's MAVLink, the
// video).  Each is listed with when it started and whether its link is back; while one is
// active and not acknowledged, a tone sounds through the Web Audio API (mutable; the setting is
// kept).  Browsers start audio only after a user gesture: the first click or key press of the
// page unlocks it.
import { $, esc } from './util.js';

const MUTE_KEY = 'auslun.alarm-muted';
const alarms = new Map(); // key -> { text, since, active, acked, restoredAt }
let ctx = null;
let beepTimer = null;
let muted = false;

//: what the tests (and the devtools) can read: tones started, whether it is sounding
export const alarmStatus = { tones: 0, sounding: false };

const clock = (ms) => new Date(ms).toLocaleTimeString([], { hour12: false });

export function raiseAlarm(key, text) {
  const a = alarms.get(key);
  if (a && a.active) {
    if (a.text !== text) { a.text = text; render(); }
    return;
  }
  alarms.set(key, { text, since: Date.now(), active: true, acked: false, restoredAt: null });
  render();
}

// The link is back: the alarm says so and stops sounding; it stays listed until acknowledged.
export function resolveAlarm(key) {
  const a = alarms.get(key);
  if (!a || !a.active) return;
  a.active = false;
  a.restoredAt = Date.now();
  if (a.acked) alarms.delete(key);
  render();
}

export function acknowledge(key) {
  const a = alarms.get(key);
  if (!a) return;
  a.acked = true;
  if (!a.active) alarms.delete(key);
  render();
}

export const activeAlarms = () => [...alarms.entries()].filter(([, a]) => a.active).map(([k]) => k);

function render() {
  const box = $('alarms');
  box.innerHTML = '';
  for (const [key, a] of alarms) {
    const div = document.createElement('div');
    div.className = `alarm ${a.active ? 'alarm-active' : 'alarm-restored'}${a.acked ? ' alarm-acked' : ''}`;
    div.dataset.key = key;
    const when = a.active ? `since ${clock(a.since)}` : `back at ${clock(a.restoredAt)} (lost at ${clock(a.since)})`;
    div.innerHTML = `<strong>${esc(a.active ? 'ALARM' : 'restored')}</strong> ${esc(a.text)} <span class="when">${esc(when)}</span>`;
    if (!a.acked) {
      const b = document.createElement('button');
      b.type = 'button';
      b.textContent = 'acknowledge';
      b.addEventListener('click', () => acknowledge(key));
      div.append(' ', b);
    }
    box.append(div);
  }
  updateSound();
}

function updateSound() {
  const need = !muted && [...alarms.values()].some((a) => a.active && !a.acked);
  alarmStatus.sounding = need;
  if (need && beepTimer === null) {
    tone();
    beepTimer = setInterval(tone, 1500);
  } else if (!need && beepTimer !== null) {
    clearInterval(beepTimer);
    beepTimer = null;
  }
}

function audio() {
  if (ctx === null) {
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (!Ctx) return null;
    ctx = new Ctx();
  }
  if (ctx.state === 'suspended') ctx.resume().catch(() => {});
  return ctx;
}

// Two short tones, 880 and 660 Hz.
function tone() {
  const ac = audio();
  if (!ac) return;
  const t0 = ac.currentTime + 0.01;
  [[880, 0], [660, 0.25]].forEach(([f, dt]) => {
    const osc = ac.createOscillator();
    const gain = ac.createGain();
    osc.type = 'square';
    osc.frequency.value = f;
    gain.gain.setValueAtTime(0.0001, t0 + dt);
    gain.gain.exponentialRampToValueAtTime(0.15, t0 + dt + 0.02);
    gain.gain.exponentialRampToValueAtTime(0.0001, t0 + dt + 0.2);
    osc.connect(gain).connect(ac.destination);
    osc.start(t0 + dt);
    osc.stop(t0 + dt + 0.22);
  });
  alarmStatus.tones += 1;
}

function showMute() {
  const b = $('alarm-mute');
  b.textContent = muted ? 'sound off' : 'sound on';
  b.setAttribute('aria-pressed', String(muted));
}

export function initAlarms() {
  try { muted = localStorage.getItem(MUTE_KEY) === '1'; } catch (_) { /* storage disabled */ }
  showMute();
  $('alarm-mute').addEventListener('click', () => {
    muted = !muted;
    try { localStorage.setItem(MUTE_KEY, muted ? '1' : '0'); } catch (_) { /* storage disabled */ }
    showMute();
    updateSound();
  });
  const unlock = () => { audio(); };
  document.addEventListener('pointerdown', unlock, { once: true, capture: true });
  document.addEventListener('keydown', unlock, { once: true, capture: true });
}
