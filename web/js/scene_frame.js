// The viser 3D scene, proxied by the server under viser/, in its iframe; until it answers,
// say so and look again every 10 s.
import { $, esc } from './util.js';

export async function initViser(attempt = 0) {
  const frame = $('viser');
  let why;
  try {
    const resp = await fetch('viser/', { cache: 'no-store' });
    if (resp.ok) { frame.removeAttribute('srcdoc'); frame.src = 'viser/'; return; }
    why = `HTTP ${resp.status} on /viser/`;
  } catch (err) {
    why = err.message || String(err);
  }
  frame.srcdoc = `<p style="color:#ccc;font:14px sans-serif;padding:8px">3D scene unavailable (${esc(why)}); `
    + 'retrying every 10 s.</p>';
  if (attempt < 30) setTimeout(() => initViser(attempt + 1), 10000);
}
