/* AUSLUN operator console: the entry module (index.html loads it with type="module").
 *
 * Plain browser JavaScript, native ES modules under js/, no build step.  Leaflet (L.CRS.Simple:
 * one map unit = one metre, x east -> lng, y north -> lat) and Leaflet-Geoman are vendored under
 * vendor/ by `make web-vendor` and loaded as classic scripts before this module.  Talks to
 * gcs_server: REST under api/ (GET api/config once at start-up: modes, colours, defaults), the
 * live state on ws/state, the 3D scene under viser/.  Every API failure ends up in #message.
 */
import { sleep } from './js/util.js';
import { api, getToken, initToken } from './js/api.js';
import { initFieldMarks, reportError, showMessage } from './js/messages.js';
import { config, defaultMission, loadConfig } from './js/config.js';
import { state } from './js/state.js';
import { createMap, map, updatePolygonInfo } from './js/map.js';
import { buildAdvancedFields, buildMission, drawSector, initMissionForm, loadMissionIntoEditor,
  polygonChanged } from './js/mission_form.js';
import { initPlanPreview } from './js/plan_preview.js';
import { initMissions, refreshMissions } from './js/missions.js';
import { initTemplates } from './js/templates.js';
import { applyState, followActiveRun, initRuns } from './js/runs.js';
import { setMode } from './js/live_panel.js';
import { connectStream } from './js/state_stream.js';
import { checkHealth } from './js/health.js';
import { initViser } from './js/scene_frame.js';
import { initCameraView } from './js/camera_view.js';

const CONFIG_RETRY_MS = 3000;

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

async function main() {
  initFieldMarks();
  initToken();
  if (typeof window.L === 'undefined' || !window.L.PM) {
    showMessage('The map libraries are missing (web/vendor/): run `make web-vendor` and reload.', 'error');
    return;
  }
  createMap({ polygonChanged });
  initMissionForm();
  initPlanPreview({ buildMission, afterPlan: drawSector });
  initMissions();
  initTemplates();
  initRuns();
  initCameraView();
  await loadConfigWhenServed();

  buildAdvancedFields();
  loadMissionIntoEditor(defaultMission(), { fit: false });
  updatePolygonInfo();
  setMode('IDLE');
  const ok = await checkHealth();
  if (!ok) showMessage('The server does not answer GET /api/health: is `auslun serve` running?', 'error');
  else if (!getToken()) showMessage('Enter the operator token (top right) to save missions and control runs.', 'info');
  refreshMissions();
  followActiveRun();
  connectStream(applyState);
  setInterval(checkHealth, 15000);
  setTimeout(initViser, 200);

  // for debugging from the devtools console
  window.auslun = { state, map, config, buildMission, api };
}

main();
