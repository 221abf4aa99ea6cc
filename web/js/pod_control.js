// The operator's actions through the camera view (token-protected; each is an event of the run):
//
// * designation: drag a box on the camera image around a vessel; on release the box (centre u
//   right and v down in [-1, 1], width and height as fractions of the image's) goes with the id
//   of the frame drawn under it (canvas.dataset.frameId) and the identity chosen (target or USV)
//   to POST api/runs/{id}/designate;
// * manual pod control: the arrow keys (pan, tilt) and + / - (zoom) while the camera view has
//   the focus, the on-screen pad, or a gamepad (mapping in gamepad.js) send rates (deg/s) to
//   POST api/runs/{id}/pod every SEND_MS while held, and zero rates once on release (the server
//   stops the rates by itself too, half a second after the last command); the run goes to MANUAL;
// * resume (the button, or the gamepad's start): POST api/runs/{id}/resume gives the pod back to
//   the mode it was taken from.
//
// Decisions: the zero rates of a release are sent again on the next tick if a command was still
// in flight (never dropped); a resume forgets the motion (no zero rates after it, which would take
// the pod again) and the gamepad is not read again until all its inputs are back at rest, so a
// stick still deflected when start is pressed does not take the pod back at once.
import { $ } from './util.js';
import { api } from './api.js';
import { reportError, showMessage } from './messages.js';
import { state } from './state.js';
import { GAMEPAD_HELP, readGamepad } from './gamepad.js';
import { isViewer, READ_ONLY } from './role.js';

const SEND_MS = 100;
const PAN_DEG_S = 10;
const ZOOM_DEG_S = 2;
const MIN_DRAG_PX = 6;

const held = new Map();  // what is held (key or pad button) -> [pitch, yaw, hfov] rates, deg/s
let timer = null;
let moving = false;  // the last rates sent were not all zero: a zero command is owed on release
let sending = false;
let padResume = false;  // the gamepad's resume button was down at the last poll (a press is an edge)
let padLatched = false;  // after a resume: the gamepad is ignored until it rests
let resumes = 0;  // resumes so far: a command answered after a resume does not owe a zero

function runId() {
  const s = state.live;
  return s && s.run_id && s.status === 'running' ? s.run_id : null;
}

const RATES = {
  up: [-PAN_DEG_S, 0, 0], down: [PAN_DEG_S, 0, 0], left: [0, PAN_DEG_S, 0], right: [0, -PAN_DEG_S, 0],
  in: [0, 0, -ZOOM_DEG_S], out: [0, 0, ZOOM_DEG_S],
};
const KEYS = { ArrowUp: 'up', ArrowDown: 'down', ArrowLeft: 'left', ArrowRight: 'right', '+': 'in', '=': 'in',
  '-': 'out', _: 'out' };

function gamepadRates() {
  const pads = typeof navigator.getGamepads === 'function' ? navigator.getGamepads() : [];
  const r = [0, 0, 0];
  let resumeDown = false;
  for (const gp of pads || []) {
    if (!gp || !gp.connected) continue;
    const g = readGamepad(gp);
    for (let i = 0; i < 3; i += 1) r[i] += g.rates[i];
    resumeDown = resumeDown || g.resume;
  }
  if (resumeDown && !padResume) resume();
  padResume = resumeDown;
  if (padLatched) {
    if (r.some((x) => x !== 0) || resumeDown) return [0, 0, 0];
    padLatched = false;
  }
  return r;
}

function currentRates() {
  const r = gamepadRates();
  for (const v of held.values()) for (let i = 0; i < 3; i += 1) r[i] += v[i];
  return r;
}

async function send(rates) {
  const rid = runId();
  if (!rid || sending || isViewer()) return;
  sending = true;
  const nonzero = rates.some((x) => x !== 0);
  const epoch = resumes;
  try {
    await api('POST', `api/runs/${rid}/pod`, {
      auth: true, what: 'manual pod control',
      body: { pitch_rate_deg_s: rates[0], yaw_rate_deg_s: rates[1], hfov_rate_deg_s: rates[2] },
    });
    if (epoch === resumes) moving = nonzero;
  } catch (err) {
    moving = false;  // the server stops the rates by itself; an error is not repeated every tick
    reportError(err);
  } finally {
    sending = false;
  }
}

function tick() {
  const r = currentRates();
  if (r.some((x) => x !== 0) || moving) send(r);
}

function press(what, rates) {
  held.set(what, rates);
  tick();
}

function release(what) {
  if (held.delete(what)) tick();
}

async function resume() {
  const rid = runId();
  if (!rid || isViewer()) return;
  moving = false;
  resumes += 1;
  padLatched = true;
  try {
    await api('POST', `api/runs/${rid}/resume`, { auth: true, body: { reason: 'operator resumed' }, what: 'resume' });
    showMessage('pod given back to the mission', 'ok');
  } catch (err) {
    reportError(err);
  }
}

// ------------------------------------------------------------------ designation by a dragged box
function initDrag(stage, canvas) {
  const rect = $('cam-drag');
  let start = null;
  const norm = (ev) => {
    const b = canvas.getBoundingClientRect();
    return { x: Math.min(Math.max((ev.clientX - b.left) / b.width, 0), 1),
      y: Math.min(Math.max((ev.clientY - b.top) / b.height, 0), 1), b };
  };
  stage.addEventListener('pointerdown', (ev) => {
    if (ev.button !== 0 || ev.target.closest('.cam-pad')) return;
    start = { ...norm(ev), px: ev.clientX, py: ev.clientY, frameId: canvas.dataset.frameId };
    stage.setPointerCapture(ev.pointerId);
    ev.preventDefault();
  });
  stage.addEventListener('pointermove', (ev) => {
    if (!start) return;
    const p = norm(ev);
    const sb = stage.getBoundingClientRect();
    const x0 = Math.min(start.x, p.x) * p.b.width + p.b.left - sb.left;
    const y0 = Math.min(start.y, p.y) * p.b.height + p.b.top - sb.top;
    Object.assign(rect.style, { left: `${x0}px`, top: `${y0}px`, width: `${Math.abs(p.x - start.x) * p.b.width}px`,
      height: `${Math.abs(p.y - start.y) * p.b.height}px` });
    rect.hidden = false;
  });
  stage.addEventListener('pointerup', async (ev) => {
    if (!start) return;
    const s = start;
    start = null;
    rect.hidden = true;
    if (Math.hypot(ev.clientX - s.px, ev.clientY - s.py) < MIN_DRAG_PX) return;
    const p = norm(ev);
    if (state.replay) { showMessage('a recorded frame of the replay takes no designation: back to live first', 'warn'); return; }
    if (isViewer()) { showMessage(`${READ_ONLY}: a designation needs the operator token`, 'warn'); return; }
    const rid = runId();
    if (!rid || !s.frameId) { showMessage('no running run or no frame to designate on', 'warn'); return; }
    const identity = $('cam-identity').value;
    const box = { u: (s.x + p.x) - 1, v: (s.y + p.y) - 1, width: Math.abs(p.x - s.x), height: Math.abs(p.y - s.y) };
    try {
      const r = await api('POST', `api/runs/${rid}/designate`, {
        auth: true, what: `${identity} designation`,
        body: { frame_id: Number(s.frameId), identity, box, reason: `box drawn on frame ${s.frameId}` },
      });
      // on the video link the box's pixels become the identity's template (the server says its size)
      const tpl = r && Array.isArray(r.template_px) ? `; the box (${r.template_px[0]}×${r.template_px[1]} px) is now its template` : '';
      showMessage(`${identity} designated on frame ${s.frameId}${tpl}`, 'ok');
    } catch (err) {
      reportError(err);
    }
  });
}

// ------------------------------------------------------------------ the gamepad's pill
function initGamepadStatus() {
  const pill = $('cam-gamepad');
  if (!pill) return;
  pill.title = GAMEPAD_HELP;
  const show = () => {
    const pads = typeof navigator.getGamepads === 'function' ? [...(navigator.getGamepads() || [])] : [];
    const gp = pads.find((p) => p && p.connected);
    pill.textContent = gp ? 'gamepad' : 'no gamepad';
    pill.classList.toggle('ok', Boolean(gp));
    pill.title = gp ? `${gp.id}${gp.mapping === 'standard' ? '' : ' (not standard: sticks only)'}. ${GAMEPAD_HELP}`
      : `no gamepad seen (press one of its buttons). ${GAMEPAD_HELP}`;
  };
  window.addEventListener('gamepadconnected', (ev) => {
    show();
    showMessage(`gamepad connected: ${ev.gamepad ? ev.gamepad.id : ''}`, 'ok');
  });
  window.addEventListener('gamepaddisconnected', show);
  show();
}

export function initPodControl() {
  const view = $('camera-view');
  const stage = view && view.querySelector('.cam-stage');
  const canvas = $('cam-canvas');
  if (!view || !stage || !canvas) return;
  for (const btn of view.querySelectorAll('.cam-pad button[data-pod]')) {
    const what = btn.dataset.pod;
    const key = `pad-${what}`;
    btn.addEventListener('pointerdown', (ev) => { ev.preventDefault(); press(key, RATES[what]); });
    for (const type of ['pointerup', 'pointerleave', 'pointercancel']) btn.addEventListener(type, () => release(key));
  }
  $('cam-resume').addEventListener('click', resume);
  view.addEventListener('keydown', (ev) => {
    const what = KEYS[ev.key];
    if (!what || ev.target.tagName === 'SELECT') return;
    ev.preventDefault();
    if (!ev.repeat) press(`key-${ev.key}`, RATES[what]);
  });
  view.addEventListener('keyup', (ev) => { if (KEYS[ev.key]) release(`key-${ev.key}`); });
  view.addEventListener('focusout', () => { for (const k of [...held.keys()]) if (k.startsWith('key-')) release(k); });
  initDrag(stage, canvas);
  initGamepadStatus();
  timer = timer || setInterval(tick, SEND_MS);
}
