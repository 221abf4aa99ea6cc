// The 3D scene as its own view: the top bar's "3D view" button (or the run panel's "full size")
// shows the viser scene full size below the top bar, with a close button (and Escape).  It is the
// run panel's one iframe (#viser in <details id="scene-box">), laid over the page rather than moved,
// so the scene loads once, when first shown, and keeps its camera between the two places.
import { $ } from './util.js';
import { state } from './state.js';
import { initViser } from './scene_frame.js';

let openedBy = null;
let boxWasOpen = false;

export function sceneViewOpen() { return document.body.classList.contains('scene-full'); }

function place() {
  const top = Math.round($('topbar').getBoundingClientRect().bottom);
  document.body.style.setProperty('--scene-top', `${top}px`);
}

export function openSceneView(opener) {
  if (sceneViewOpen()) return;
  const box = $('scene-box');
  boxWasOpen = box.open;
  openedBy = opener || null;
  if (!state.viserStarted) { state.viserStarted = true; initViser(); }
  box.open = true;
  place();
  document.body.classList.add('scene-full');
  $('scene-view-bar').hidden = false;
  $('scene-open').setAttribute('aria-pressed', 'true');
  $('viser').setAttribute('title', 'the 3D scene, full size');
  $('scene-close').focus();
}

export function closeSceneView() {
  if (!sceneViewOpen()) return;
  document.body.classList.remove('scene-full');
  $('scene-view-bar').hidden = true;
  $('scene-open').setAttribute('aria-pressed', 'false');
  $('viser').setAttribute('title', 'viser 3D scene');
  if (!boxWasOpen) $('scene-box').open = false;
  if (openedBy) openedBy.focus();
  openedBy = null;
}

export function initSceneView() {
  const bar = document.createElement('div');
  bar.id = 'scene-view-bar';
  bar.className = 'scene-view-bar';
  bar.hidden = true;
  bar.setAttribute('role', 'group');
  bar.setAttribute('aria-label', '3D view');
  bar.innerHTML = '<strong>3D scene</strong><span class="muted">drag to orbit, right-drag to pan, scroll to zoom;'
    + ' the legend and the mode are in the scene\'s panel</span>'
    + '<a href="viser/" target="_blank" rel="noopener">own tab</a>'
    + '<button id="scene-close" type="button" title="close the 3D view (Esc)">close</button>';
  document.body.append(bar);
  $('scene-open').addEventListener('click', (ev) => {
    if (sceneViewOpen()) closeSceneView(); else openSceneView(ev.currentTarget);
  });
  $('scene-full').addEventListener('click', (ev) => openSceneView(ev.currentTarget));
  $('scene-close').addEventListener('click', closeSceneView);
  $('scene-box').addEventListener('toggle', () => { if (!$('scene-box').open) closeSceneView(); });
  window.addEventListener('keydown', (ev) => {
    if (ev.key === 'Escape' && sceneViewOpen() && !document.querySelector('dialog[open]')) closeSceneView();
  });
  window.addEventListener('resize', () => { if (sceneViewOpen()) place(); });
}
