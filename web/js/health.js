// The server pill of the top bar (GET /api/health): status, version, link and, on a MAVLink
// link, whether the vehicle is ready and, with a video stream, its state, rate, timing and latency;
// while the store's writes fail (a full disk), the storage error.
import { setPill } from './util.js';
import { api } from './api.js';
import { state } from './state.js';
import { clearMessage } from './messages.js';

// The video link, for an operator: streaming or not, frames/s, how frames are timed, the latency.
export function videoText(video) {
  if (!video) return '';
  if (video.state !== 'streaming') return ` · video ${video.state}${video.last_error ? ' (' + video.last_error + ')' : ''}`;
  const timing = video.timing === 'sei' ? 'stamped' : 'arrival-timed';
  return ` · video ${video.fps} fps, ${timing}, ${video.latency_ms} ms`
    + (video.frames_lost ? `, ${video.frames_lost} lost` : '');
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
    const storage = h.storage && !h.storage.ok
      ? ` · storage ${h.storage.writes_ok ? 'failed' : 'failing'}: ${h.storage.last_error}` : '';
    setPill('server-status', `server ${h.status}${h.version ? ' · v' + h.version : ''}${storage}${link}${videoText(v && v.video)}`,
      h.status === 'ok' && (!v || v.ready) && videoOk(v && v.video));
    return true;
  } catch (err) {
    setPill('server-status', 'server: unreachable', false);
    return false;
  }
}

// Whether the server takes the token in the field (GET /api/auth): said at once, not at the
// first action.
let tokenSeq = 0;
export async function checkToken(token) {
  const seq = ++tokenSeq;
  if (!token) { setPill('token-status', 'no token', false); state.tokenOk = false; return false; }
  let ok = false;
  let text = 'token: cannot check';
  try {
    const resp = await fetch('api/auth', { headers: { Authorization: `Bearer ${token}`, Accept: 'application/json' },
      cache: 'no-store' });
    ok = resp.ok;
    text = ok ? 'token accepted' : (resp.status === 401 ? 'token rejected' : `token: HTTP ${resp.status}`);
  } catch (_) { /* the server is down: said by the server pill */ }
  if (seq !== tokenSeq) return ok; // a newer check is under way
  state.tokenOk = ok;
  setPill('token-status', text, ok);
  return ok;
}
