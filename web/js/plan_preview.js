// The live plan preview: every edit (debounced 0.3 s) sends the mission to POST /api/plan;
// the times, coverage, rings and warnings are shown, and on the map each sweep's footprint
// (the server's annular sector) and its optical axis path.  Stale answers are dropped.
import { $, fmt } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { clearFieldMarks, markFields, reportError, showMessage } from './messages.js';
import { arcPoints, layers, polygonVertices } from './map.js';
import { bearingText } from './compass.js';
import { FOOTPRINT_PANE, footprintLatLngs, footprintTooltip, ringColour } from './footprints.js';

const SWEEP_COLOUR = '#e03131';
const PREVIEW_FIELDS = ['preview-total', 'preview-baseline', 'preview-reduction', 'preview-split', 'preview-coverage',
  'preview-rings'];
// set by initPlanPreview: the form's mission, and what to redraw once a plan is shown
const hooks = { buildMission: null, afterPlan: () => {} };

export function initPlanPreview({ buildMission, afterPlan }) {
  hooks.buildMission = buildMission;
  hooks.afterPlan = afterPlan;
}

function clearPreview(statusText) {
  for (const id of PREVIEW_FIELDS) $(id).textContent = '–';
  $('preview-warnings').innerHTML = '';
  $('preview-status').textContent = statusText;
  layers.plan.clearLayers();
  state.lastPlan = null;
}

export function schedulePreview({ keepClean = false } = {}) {
  if (!keepClean) state.dirty = true;
  clearTimeout(state.previewTimer);
  if (polygonVertices().length >= 3) $('preview-status').textContent = 'planning…';
  state.previewTimer = setTimeout(runPreview, 300);
}

async function runPreview() {
  const { mission, errors } = hooks.buildMission();
  const seq = ++state.previewSeq;
  if (mission.polygon.length < 3) {
    clearPreview('draw a polygon (≥ 3 vertices) to preview the plan');
    return;
  }
  if (errors.length) {
    clearPreview('fix the highlighted fields');
    markFields(errors.map((e) => e.field));
    showMessage(`Plan preview not sent: ${errors.map((e) => `${e.field}: ${e.reason}`).join('; ')}`, 'error');
    return;
  }
  try {
    const plan = await api('POST', 'api/plan', { body: mission, what: 'Plan preview' });
    if (seq !== state.previewSeq) return; // a newer edit is being planned
    clearFieldMarks();
    showPlan(plan, mission);
  } catch (err) {
    if (seq !== state.previewSeq) return;
    clearPreview('no preview: see the message above');
    reportError(err, 'Plan preview');
  }
}

function showPlan(plan, mission) {
  state.lastPlan = plan;
  const base = plan.baseline || null;
  $('preview-total').textContent = fmt(plan.total_time_s, 1, ' s');
  $('preview-baseline').textContent = base ? fmt(base.total_time_s, 1, ' s') : '–';
  const red = plan.comparison && plan.comparison.time_reduction_pct;
  $('preview-reduction').textContent = fmt(red, 1, ' %');
  $('preview-split').textContent = `${fmt(plan.scan_time_s, 1, ' s')} / ${fmt(plan.reposition_time_s, 1, ' s')}`;
  $('preview-coverage').textContent = fmt(100 * plan.coverage_fraction, 2, ' %');
  const rings = plan.rings || [];
  $('preview-rings').textContent = rings.length
    ? rings.map((r) => `${fmt(r.range_m, 0)} m @ ${fmt(r.pitch_deg, 2)}°`).join(', ') : 'none';
  const warn = $('preview-warnings');
  warn.innerHTML = '';
  for (const w of plan.warnings || []) {
    const li = document.createElement('li');
    li.textContent = w;
    warn.append(li);
  }
  $('preview-status').textContent = `planned (${plan.strategy || 'auto'}); on the map: each sweep's footprint `
    + '(coloured by ring) and its optical axis (red)';
  drawPlan(plan, mission);
  hooks.afterPlan();
}

function sweepTooltip(f) {
  return `ring ${f.ring + 1}, segment ${f.segment + 1}: optical axis at ${fmt(f.axis_m, 0)} m, bearings `
    + `${bearingText(f.yaw_start_deg)} → ${bearingText(f.yaw_end_deg)}, pitch ${fmt(f.pitch_deg, 2)}° down, `
    + `HFOV ${fmt(f.hfov_deg, 2)}°, chain ${f.chain + 1}`;
}

// Each segment's footprint on the water (the server's annular sector, coloured by ring) and,
// over it, its optical axis path at the centre range, in red.
function drawPlan(plan, mission) {
  const planLayer = layers.plan;
  planLayer.clearLayers();
  const ux = mission.uav.x;
  const uy = mission.uav.y;
  const fps = plan.footprints || [];
  for (const f of fps) {
    const colour = ringColour(f.ring);
    const poly = L.polygon(footprintLatLngs(f), {
      pane: FOOTPRINT_PANE, color: colour, weight: 0.6, opacity: 0.6, fillColor: colour, fillOpacity: 0.22,
      pmIgnore: true, snapIgnore: true, className: 'auslun-footprint',
    });
    poly.bindTooltip(footprintTooltip(f), { sticky: true });
    planLayer.addLayer(poly);
  }
  for (const f of fps) {
    const line = L.polyline(arcPoints(ux, uy, f.axis_m, f.yaw_start_deg, f.yaw_end_deg),
      { color: SWEEP_COLOUR, weight: 2.5, opacity: 0.9, pmIgnore: true, snapIgnore: true, className: 'auslun-sweep' });
    line.bindTooltip(sweepTooltip(f), { sticky: true });
    planLayer.addLayer(line);
  }
}
