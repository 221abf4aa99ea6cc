// #message (the last success or error: never a silent failure) and the outlined form fields.
import { $ } from './util.js';
import { ApiError } from './api.js';

export function showMessage(text, level = 'info') {
  const el = $('message');
  el.textContent = text;
  el.className = `msg-${level}`;
  el.dataset.level = level;
  el.dataset.time = String(Date.now());
  if (level === 'error') console.warn('[console]', text); // eslint-disable-line no-console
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

export function reportError(err, prefix) {
  const msg = err instanceof ApiError ? err.message : `${prefix || 'error'}: ${err && err.message ? err.message : err}`;
  showMessage(msg, 'error');
  if (err instanceof ApiError && err.fields.length) markFields(err.fields);
}

// Editing a field clears its mark.
export function initFieldMarks() {
  document.addEventListener('input', (ev) => {
    if (ev.target && ev.target.classList) ev.target.classList.remove('invalid');
  }, true);
}
