// WS /ws/state: the live state, one message per update; reconnects by itself (backing off to
// 5 s) and says so in the top bar.
import { setPill } from './util.js';
import { state } from './state.js';
import { showMessage } from './messages.js';

export function connectStream(onState) {
  const url = new URL('ws/state', document.baseURI);
  url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
  const retry = () => setTimeout(() => connectStream(onState), state.wsRetry);
  let ws;
  try { ws = new WebSocket(url.toString()); } catch (err) {
    setPill('ws-status', 'stream: error', false);
    showMessage(`Live stream: cannot open ${url} (${err.message})`, 'error');
    retry();
    return;
  }
  state.ws = ws;
  ws.onopen = () => {
    state.wsOpen = true;
    state.wsRetry = 500;
    setPill('ws-status', 'stream: live', true);
  };
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch (_) { return; }
    if (msg && (msg.type === 'state' || msg.type === undefined)) onState(msg);
    else if (msg && msg.type === 'error') showMessage(`Live stream: ${msg.detail || msg.message || JSON.stringify(msg)}`, 'error');
  };
  ws.onclose = () => {
    const was = state.wsOpen;
    state.wsOpen = false;
    setPill('ws-status', 'stream: reconnecting', false);
    if (was) showMessage('Live stream lost; reconnecting (the run panel polls the server meanwhile).', 'warn');
    state.wsRetry = Math.min(5000, state.wsRetry * 2);
    retry();
  };
  ws.onerror = () => { /* onclose follows and reports */ };
}
