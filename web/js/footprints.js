// The plan's footprints on the map: each segment's annular sector on the water as POST /api/plan
// computes it (near .. far range of the image band, the yaws its optical axis sweeps), and,
// for the followed run, the part searched so far from the live state's scan progress
// (segment flown, fraction of its yaw span swept, passes).  No optics here: the server gives
// the ranges, the console only cuts a sector at the swept yaw.
import { fmt } from './util.js';
import { api } from './api.js';
import { showMessage } from './messages.js';
import { arcPoints, layers } from './map.js';
import { bearingText } from './compass.js';
import { setSearchedStatus } from './map_controls.js';

export const RING_COLOURS = ['#0b7285', '#5f3dc4', '#e67700', '#2b8a3e', '#c2255c', '#1864ab'];
export const SEARCHED_COLOUR = '#2f9e44';
export const FOOTPRINT_PANE = 'footprintPane';
export const SEARCHED_PANE = 'searchedPane';

export const ringColour = (i) => RING_COLOURS[i % RING_COLOURS.length];

// [lat, lng] outline of a footprint as the server drew it (x east -> lng, y north -> lat).
export function footprintLatLngs(f) {
  return (f.polygon_xy_m || []).map((p) => [p[1], p[0]]);
}

// [lat, lng] outline of the part of footprint f swept from its start yaw: fraction 0..1.
export function sweptLatLngs(cx, cy, f, fraction) {
  const a0 = f.yaw_start_deg;
  const a1 = a0 + Math.min(Math.max(fraction, 0), 1) * (f.yaw_end_deg - a0);
  return arcPoints(cx, cy, f.far_m, a0, a1, 1).concat(arcPoints(cx, cy, f.near_m, a1, a0, 1));
}

export function footprintTooltip(f) {
  const turn = f.yaw_end_deg >= f.yaw_start_deg ? 'anticlockwise' : 'clockwise';
  return `ring ${f.ring + 1}, segment ${f.segment + 1}: footprint ${fmt(f.near_m, 0)}–${fmt(f.far_m, 0)} m`
    + `${f.far_capped ? ' (far edge cut)' : ''}, bearings ${bearingText(f.yaw_start_deg)} → `
    + `${bearingText(f.yaw_end_deg)} (${turn}), pitch ${fmt(f.pitch_deg, 2)}° down, HFOV ${fmt(f.hfov_deg, 2)}°`;
}

// ------------------------------------------------------------------ the followed run
const run = {
  id: null, pending: null, footprints: [], uav: null, drawnFull: 0, passes: -1, partial: null, earlier: null,
};

export function resetRunCoverage() {
  run.id = null;
  run.pending = null;
  run.footprints = [];
  run.uav = null;
  layers.runPlan.clearLayers();
  clearSearched();
  setSearchedStatus(null);
}

function clearSearched() {
  layers.searched.clearLayers();
  run.drawnFull = 0;
  run.passes = -1;
  run.partial = null;
  run.earlier = null;
}

const searchedStyle = (opacity) => ({
  pane: SEARCHED_PANE, stroke: false, fillColor: SEARCHED_COLOUR, fillOpacity: opacity, interactive: false,
  pmIgnore: true, snapIgnore: true, className: 'auslun-searched',
});

// The run's mission and its plan's footprints (the run executes the plan of its saved mission).
async function loadRunPlan(runId) {
  const rec = await api('GET', `api/runs/${encodeURIComponent(runId)}`, { what: 'Reading the run' });
  const m = await api('GET', `api/missions/${encodeURIComponent(rec.mission_id)}`, { what: 'Reading the run\'s mission' });
  const plan = await api('POST', 'api/plan', { body: m.mission, what: 'Planning the run\'s mission' });
  return { mission: m.mission, footprints: plan.footprints || [] };
}

function ensureRunPlan(runId) {
  if (!runId || run.id === runId) return;
  resetRunCoverage();
  run.id = runId;
  const pending = loadRunPlan(runId);
  run.pending = pending;
  pending.then(({ mission, footprints }) => {
    if (run.pending !== pending) return; // another run meanwhile
    run.pending = null;
    run.footprints = footprints;
    run.uav = [Number(mission.uav.x), Number(mission.uav.y)];
    for (const f of footprints) {
      layers.runPlan.addLayer(L.polygon(footprintLatLngs(f), {
        pane: FOOTPRINT_PANE, color: ringColour(f.ring), weight: 1, dashArray: '4 3', fill: false, opacity: 0.8,
        interactive: false, pmIgnore: true, snapIgnore: true, className: 'auslun-run-footprint',
      }));
    }
  }).catch((err) => {
    if (run.pending !== pending) return;
    run.pending = null;
    showMessage(`The map cannot show run ${runId}'s searched area: ${err.message}`, 'warn');
  });
}

// One live state: the swept part of each footprint, filled.
export function drawRunCoverage(s) {
  ensureRunPlan(s.run_id);
  const scan = s.scan;
  const fps = run.footprints;
  if (!scan || !fps.length || !run.uav) {
    if (!scan) setSearchedStatus(null);
    return;
  }
  const seg = Math.min(Math.max(0, scan.segment | 0), fps.length);
  if (scan.passes !== run.passes || seg < run.drawnFull) {
    clearSearched();
    run.passes = scan.passes;
    if (scan.passes > 0) { // a whole pass flown before: everything was searched once
      run.earlier = L.layerGroup(fps.map((f) => L.polygon(footprintLatLngs(f), Object.assign(searchedStyle(0.12),
        { className: 'auslun-searched-earlier' }))));
      layers.searched.addLayer(run.earlier);
    }
  }
  for (; run.drawnFull < seg; run.drawnFull++) {
    layers.searched.addLayer(L.polygon(footprintLatLngs(fps[run.drawnFull]), searchedStyle(0.35)));
  }
  const [cx, cy] = run.uav;
  if (seg < fps.length && scan.swept_fraction > 0) {
    const pts = sweptLatLngs(cx, cy, fps[seg], scan.swept_fraction);
    if (run.partial) run.partial.setLatLngs(pts);
    else {
      run.partial = L.polygon(pts, Object.assign(searchedStyle(0.35), { className: 'auslun-searched auslun-searched-partial' }));
      layers.searched.addLayer(run.partial);
    }
  } else if (run.partial) {
    layers.searched.removeLayer(run.partial);
    run.partial = null;
  }
  const done = seg >= fps.length;
  setSearchedStatus({
    segment: seg, fraction: done ? 1 : scan.swept_fraction, total: fps.length, pass: scan.passes + 1,
    text: done ? `all ${fps.length} segments (pass ${scan.passes + 1})`
      : `${seg} of ${fps.length} segments + ${fmt(100 * scan.swept_fraction, 0)} % of the next (pass ${scan.passes + 1})`,
  });
}
