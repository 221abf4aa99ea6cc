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
