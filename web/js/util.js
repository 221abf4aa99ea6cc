// Small DOM and formatting helpers shared by every module of the console.

export const $ = (id) => document.getElementById(id);

export const fmt = (v, digits = 1, unit = '') => (typeof v === 'number' && isFinite(v)) ? `${v.toFixed(digits)}${unit}` : '–';
export const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
export const round2 = (v) => Math.round(v * 100) / 100;
export const deg2rad = (d) => d * Math.PI / 180;
export const sleep = (ms) => new Promise((resolve) => { setTimeout(resolve, ms); });

export function setValue(id, v) { $(id).value = (v === undefined || v === null) ? '' : String(v); }

// The status pills of the top bar (server, stream).
export function setPill(id, text, ok) {
  const el = $(id);
  el.textContent = text;
  el.className = `pill ${ok ? 'ok' : 'bad'}`;
}

// An age in seconds as an operator reads it ("0.4 s", "12 s", "3 min 5 s").
export function ageText(s) {
  if (typeof s !== 'number' || !isFinite(s)) return '–';
  if (s < 10) return `${Math.max(0, s).toFixed(1)} s`;
  if (s < 120) return `${Math.round(s)} s`;
  return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
}

// A number for display: at most `sig` significant digits, no trailing zeros (63.49, 1.778).
export const tidy = (v, sig = 4) => (typeof v === 'number' && isFinite(v) ? String(Number(v.toPrecision(sig))) : '');
