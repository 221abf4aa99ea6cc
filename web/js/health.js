// The server pill of the top bar (GET /api/health): status, version, link and, on a MAVLink
// link, whether the vehicle is ready, whether the link is signed and what signing dropped, and,
// with a video stream, its state, rate, timing and latency; while the store's writes fail (a full
// disk), the storage error.
import { setPill } from './util.js';
import { api, closeSession, getToken, openSession } from './api.js';
import { state } from './state.js';
import { clearMessage, showMessage } from './messages.js';
import { applyRole } from './role.js';

// The video link, for an operator: streaming or not, frames/s, how frames are timed, the latency.
export function videoText(video) {
  if (!video) return '';
  if (video.state !== 'streaming') return ` · video ${video.state}${video.last_error ? ' (' + video.last_error + ')' : ''}`;
  const timing = video.timing === 'sei' ? 'stamped' : 'arrival-timed';
  return ` · video ${video.fps} fps, ${timing}, ${video.latency_ms} ms`
    + (video.frames_lost ? `, ${video.frames_lost} lost` : '');
}

// MAVLink signing, for an operator: on or off, and what it dropped (unsigned, badly signed,
// replayed), only the kinds that happened: "MAVLink signing: on · 3 unsigned dropped".
const DROP_WORDS = { unsigned: 'unsigned', bad_signature: 'badly signed', replayed: 'replayed' };
export function signingText(signing) {
  if (!signing) return '';
  if (!signing.on) return ' · MAVLink signing: off';
  const dropped = signing.dropped || {};
  const parts = Object.keys(DROP_WORDS).filter((k) => dropped[k] > 0).map((k) => `${dropped[k]} ${DROP_WORDS[k]}`);
  return ' · MAVLink signing: on' + (parts.length ? ` · ${parts.join(', ')} dropped` : '');
}

function videoOk(video) {
  return !video || video.state === 'streaming';
}

export async function checkHealth() {
  try {
    const h = await api('GET', 'api/health', { what: 'Health check' });
    state.health = h;
    clearMessage('server');
    const v = h.vehicle;
    const link = h.link === 'mavlink' && v
      ? ` · MAVLink ${v.device}: ${v.ready ? 'vehicle ready' : 'waiting (' + v.missing.join('; ') + ')'}`
      : (h.link ? ` · link ${h.link}` : '');
    const signing = h.link === 'mavlink' && v ? signingText(v.signing) : '';
    const storage = h.storage && !h.storage.ok
      ? ` · storage ${h.storage.writes_ok ? 'failed' : 'failing'}: ${h.storage.last_error}` : '';
    setPill('server-status', `server ${h.status}${h.version ? ' · v' + h.version : ''}${storage}${link}${signing}`
      + videoText(v && v.video),
      h.status === 'ok' && (!v || v.ready) && videoOk(v && v.video));
    return true;
  } catch (err) {
    if (err.status === 401) {  // off loopback, without a valid token: the server is there
      setPill('server-status', 'server: token needed', false);
      return true;
    }
    setPill('server-status', 'server: unreachable', false);
    return false;
  }
}

// Whether the server takes the token in the field, and as whose (POST /api/session, which also
// sets the session cookie): said at once, not at the first action.  state.tokenOk: the operator's
// (commands); state.role: 'operator', 'viewer' (read-only: the command controls are off) or null.
let tokenSeq = 0;
let lastCheck = 0;
export async function checkToken(token) {
  const seq = ++tokenSeq;
  lastCheck = performance.now();
  let role = null;
  let text = 'no token';
  if (!token) {
    if (state.role) closeSession();
  } else {
    text = 'token: cannot check';
    try {
      const session = await openSession(token);
      role = session ? session.role : null;
      if (session) state.readsNeedToken = session.reads_need_token;
      text = !session ? 'token rejected' : (role === 'operator' ? 'token accepted' : 'viewer: read-only');
    } catch (_) { /* the server is down: said by the server pill */ }
  }
  if (seq !== tokenSeq) return role === 'operator'; // a newer check is under way
  const changed = state.role !== role;
  state.role = role;
  state.tokenOk = role === 'operator';
  setPill('token-status', text, role !== null);
  if (changed) {
    applyRole();
    if (role === 'viewer') showMessage('viewer token: read-only; reads and watching work, commands need the operator token.', 'info');
  }
  return state.tokenOk;
}

// Renew the session (its cookie lasts an hour): every few minutes, and when a stream closed (the
// cookie may have run out while the machine slept); at most once every 5 s.
export function renewSession() {
  if (getToken() && performance.now() - lastCheck > 5000) checkToken(getToken());
}
