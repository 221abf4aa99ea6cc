// The viser 3D scene, proxied by the server under viser/, in its iframe; until it answers,
// say so and look again every 10 s.
//
// Decision: when the console is on a loopback name (127.0.0.1 or localhost), the iframe is
// loaded from the other one.  It is the same server, but another site for the browser, whose
// site isolation then runs the scene in its own renderer process: with software WebGL (no GPU),
// reading each scene frame back for the compositor (GLES2 ReadPixels) otherwise ran on the
// console's own main thread, 100-300 ms a frame while the scene is shown, and every click of the
// console waited for it.  On any other host name the scene stays on the console's origin (one
// process; the figures in README are for loopback).  If the other name does not answer (a
// server bound to one loopback address only), or the scene needs the console's session cookie
// (`--require-token`: the cookie is the console's host's, the other name has none), the
// console's origin is used.
import { $, esc } from './util.js';

const OTHER_LOOPBACK = { '127.0.0.1': 'localhost', localhost: '127.0.0.1' };

/** The scene's URL on the other loopback name, or null on a non-loopback host. */
export function crossSiteSceneUrl(loc = window.location) {
  const other = OTHER_LOOPBACK[loc.hostname];
  if (!other) return null;
  const url = new URL('viser/', loc.href);
  url.hostname = other;
  return url.href;
}

async function reachable(url) {
  try {
    await fetch(url, { method: 'HEAD', mode: 'no-cors', cache: 'no-store' });  // an opaque answer is an answer
    return true;
  } catch {
    return false;
  }
}

export async function initViser(attempt = 0) {
  const frame = $('viser');
  let why;
  try {
    const resp = await fetch('viser/', { cache: 'no-store' });
    if (resp.ok) {
      // without a cookie, does the scene answer? (no: reads need the session, which the other
      // loopback name does not have)
      const open = await fetch('viser/', { cache: 'no-store', credentials: 'omit' }).then((r) => r.ok, () => false);
      const cross = open ? crossSiteSceneUrl() : null;
      frame.removeAttribute('srcdoc');
      frame.src = cross && await reachable(cross) ? cross : 'viser/';
      return;
    }
    why = `HTTP ${resp.status} on /viser/`;
  } catch (err) {
    why = err.message || String(err);
  }
  frame.srcdoc = `<p style="color:#ccc;font:14px sans-serif;padding:8px">3D scene unavailable (${esc(why)}); `
    + 'retrying every 10 s.</p>';
  if (attempt < 30) setTimeout(() => initViser(attempt + 1), 10000);
}
