/* AUSLUN operator console: the entry module (index.html loads it with type="module").
 *
 * Plain browser JavaScript, native ES modules under js/, no build step.  Leaflet (L.CRS.Simple:
 * one map unit = one metre, x east -> lng, y north -> lat) and Leaflet-Geoman are vendored under
 * vendor/ by `make web-vendor` and loaded as classic scripts before this module.  Talks to
 * gcs_server: REST under api/ (GET api/config once at start-up: modes, colours, defaults), the
 * live state on ws/state, the 3D scene under viser/.  Every API failure ends up in #message.
 * The token in the field is traded for the session cookie first (POST api/session): off loopback
 * nothing but the page itself is served without it.
 */
import { $, sleep } from './js/util.js';
import { api, getToken, initToken } from './js/api.js';
import { initFieldMarks, reportError, showMessage } from './js/messages.js';
import { config, defaultMission, loadConfig } from './js/config.js';
import { state } from './js/state.js';
import { createMap, map, updatePolygonInfo } from './js/map.js';
import { buildAdvancedFields, buildMission, drawSector, initMissionForm, loadMissionIntoEditor,
  polygonChanged } from './js/mission_form.js';
import { initPlanPreview } from './js/plan_preview.js';
import { initMapControls } from './js/map_controls.js';
import { initMissions, refreshMissions } from './js/missions.js';
import { initTemplates } from './js/templates.js';
import { applyState, followActiveRun, initRuns, restoreLastRun, updateControls } from './js/runs.js';
import { setMode } from './js/live_panel.js';
import { connectStream } from './js/state_stream.js';
import { checkHealth, checkToken, renewSession } from './js/health.js';
import { initViser } from './js/scene_frame.js';
import { initAlarms, alarmStatus } from './js/alarms.js';
import { initLiveness } from './js/liveness.js';
import { initCameraView } from './js/camera_view.js';
import { initPodControl } from './js/pod_control.js';
import { initReplay } from './js/replay.js';
import { initSceneView } from './js/scene_view.js';

const CONFIG_RETRY_MS = 3000;
const SESSION_RENEW_MS = 10 * 60 * 1000; // the session cookie lasts an hour

// The console cannot lay out its form without the served configuration: wait for it.
async function loadConfigWhenServed() {
  for (;;) {
    try {
      await loadConfig();
      return;
    } catch (err) {
      reportError(err);
      await checkHealth();
      await sleep(CONFIG_RETRY_MS);
    }
  }
}

// The drawing toolbar's buttons are links with an icon only: give each its name (its tooltip)
// for screen readers.
function labelMapButtons() {
  for (const a of document.querySelectorAll('#map .leaflet-buttons-control-button')) {
    const title = a.closest('[title]');
    if (title && !a.getAttribute('aria-label')) a.setAttribute('aria-label', title.getAttribute('title'));
  }
}

async function main() {
  initFieldMarks();
  initToken();
  initAlarms();
  initLiveness();
  let tokenTimer = null;
  $('token').addEventListener('input', () => {
    clearTimeout(tokenTimer);
    tokenTimer = setTimeout(async () => { await checkToken(getToken()); updateControls(); }, 300);
  });
  if (typeof window.L === 'undefined' || !window.L.PM) {
    showMessage('The map libraries are missing (web/vendor/): run `make web-vendor` and reload.', 'error');
    return;
  }
  createMap({ polygonChanged });
  initMapControls();
  labelMapButtons();
  initMissionForm();
  initPlanPreview({ buildMission, afterPlan: drawSector });
  initMissions();
  initTemplates();
  initRuns();
  initCameraView();
  initPodControl();
  initReplay();
  initSceneView();
  await checkToken(getToken()); // the session first: off loopback the configuration needs it
  await loadConfigWhenServed();

  buildAdvancedFields();
  loadMissionIntoEditor(defaultMission(), { fit: false });
  updatePolygonInfo();
  setMode('IDLE');
  const ok = await checkHealth();
  if (!ok) showMessage('The server does not answer GET /api/health: is `auslun serve` running?', 'error', { key: 'server' });
  else if (!getToken()) showMessage('Enter the operator token (top right) to save missions and control runs.', 'info');
  refreshMissions();
  followActiveRun();
  // after a reconnection: the run and mission the server has (it may have restarted)
  connectStream(applyState, () => { checkHealth(); checkToken(getToken()); refreshMissions(); restoreLastRun(); });
  setInterval(checkHealth, 5000);
  setInterval(renewSession, SESSION_RENEW_MS);
  // the 3D scene loads only when its panel is opened: the console stays fast without it
  const scene = $('scene-box');
  scene.addEventListener('toggle', () => { if (scene.open && !state.viserStarted) { state.viserStarted = true; initViser(); } });
  updateControls();

  // for debugging from the devtools console, and for the browser tests
  window.auslun = { state, map, config, buildMission, api, alarmStatus };
}

main();
