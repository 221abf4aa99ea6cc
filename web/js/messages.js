// #message (the last success or error: never a silent failure) and the outlined form fields.
import { $ } from './util.js';
import { ApiError } from './api.js';

// How long a message stays (ms) by level; errors stay until replaced or resolved (their key).
const TTL_MS = { ok: 8000, info: 8000, warn: 20000, error: 0 };
let current = { key: null, timer: null };

// Show one message.  `key` names the condition it is about ('server', 'action', ...), so that it
// can be cleared when that condition ends (clearMessage); ok / info / warn messages fade by
// themselves.  The bar keeps one line (its height never changes: the controls below never move);
// the whole text is in its tooltip.
export function showMessage(text, level = 'info', { key = null, ttlMs } = {}) {
  const el = $('message');
  el.textContent = text;
  el.title = text;
  el.className = `msg-${level}`;
  el.dataset.level = level;
  el.dataset.key = key || '';
  el.dataset.time = String(Date.now());
  if (current.timer) clearTimeout(current.timer);
  const ttl = ttlMs ?? TTL_MS[level] ?? 0;
  current = { key, timer: ttl > 0 ? setTimeout(() => resetMessage(), ttl) : null };
  if (level === 'error') console.warn('[console]', text); // eslint-disable-line no-console
}

function resetMessage() {
  const el = $('message');
  el.textContent = 'Ready.';
  el.title = '';
  el.className = 'msg-info';
  el.dataset.level = 'info';
  el.dataset.key = '';
  if (current.timer) clearTimeout(current.timer);
  current = { key: null, timer: null };
}

// The condition `key` is over: its message goes (another message stays).
export function clearMessage(key) {
  if (key && current.key === key) resetMessage();
}

export function clearFieldMarks() {
  document.querySelectorAll('.invalid').forEach((el) => el.classList.remove('invalid'));
}

// Outline the inputs of the named fields (`uav.z`, `search.ring_overlap`, `polygon[2]`...).
export function markFields(fields) {
  clearFieldMarks();
  for (const f of fields) {
    const base = String(f).replace(/\[\d+\]$/, '').replace(/^mission\./, '');
    const candidates = [base, base.split('.')[0]];
    for (const c of candidates) {
      const el = document.querySelector(`[data-field="${CSS.escape(c)}"]`);
      if (el) { el.classList.add('invalid'); break; }
    }
  }
}

export function reportError(err, prefix, key = 'action') {
  const msg = err instanceof ApiError ? err.message : `${prefix || 'error'}: ${err && err.message ? err.message : err}`;
  // a server that cannot be reached is the liveness alarm's business: its message goes when the
  // server is back
  showMessage(msg, 'error', { key: err instanceof ApiError && err.status === 0 ? 'server' : key });
  if (err instanceof ApiError && err.fields.length) markFields(err.fields);
}

// Editing a field clears its mark.
export function initFieldMarks() {
  document.addEventListener('input', (ev) => {
    if (ev.target && ev.target.classList) ev.target.classList.remove('invalid');
  }, true);
}
