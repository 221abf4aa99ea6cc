// WS /ws/state: the live state, one message per update; reconnects by itself (backing off to
// 5 s) and says so in the top bar.  Each message is stamped on arrival (liveness.js); after a
// reconnection `onReconnect` restores what the server has (the run may have ended meanwhile, or
// the server may have restarted).
import { setPill } from './util.js';
import { state } from './state.js';
import { clearMessage, showMessage } from './messages.js';
import { noteState } from './liveness.js';
import { renewSession } from './health.js';

export function connectStream(onState, onReconnect) {
  const url = new URL('ws/state', document.baseURI);
  url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
  const retry = () => setTimeout(() => connectStream(onState, onReconnect), state.wsRetry);
  let ws;
  try { ws = new WebSocket(url.toString()); } catch (err) {
    setPill('ws-status', 'live stream: error', false);
    showMessage(`Live stream: cannot open ${url} (${err.message})`, 'error', { key: 'server' });
    retry();
    return;
  }
  state.ws = ws;
  ws.onopen = () => {
    const wasLost = state.streamLost;
    state.wsOpen = true;
    state.streamLost = false;
    state.wsRetry = 500;
    setPill('ws-status', 'live stream: on', true);
    clearMessage('server');
    if (wasLost && onReconnect) onReconnect();
  };
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch (_) { return; }
    if (msg && (msg.type === 'state' || msg.type === undefined)) {
      noteState();
      onState(msg);
    } else if (msg && msg.type === 'error') {
      showMessage(`Live stream: ${msg.detail || msg.message || JSON.stringify(msg)}`, 'error', { key: 'server' });
    }
  };
  ws.onclose = () => {
    const was = state.wsOpen;
    state.wsOpen = false;
    state.streamLost = true;
    setPill('ws-status', 'live stream: reconnecting', false);
    if (was) showMessage('Live stream lost; reconnecting.', 'warn', { key: 'server', ttlMs: 0 });
    state.wsRetry = Math.min(5000, state.wsRetry * 2);
    renewSession(); // off loopback the session may have run out
    retry();
  };
  ws.onerror = () => { /* onclose follows and reports */ };
}
