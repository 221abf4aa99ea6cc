// The live plan preview: every edit (debounced 0.3 s) sends the mission to POST /api/plan;
// the times, coverage, rings and warnings are shown and the rings and sweeps drawn on the map.
// Stale answers are dropped.
import { $, fmt } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { clearFieldMarks, markFields, reportError, showMessage } from './messages.js';
import { arcPoints, ignore, layers, polygonVertices } from './map.js';

const RING_COLOURS = ['#0b7285', '#5f3dc4', '#e67700', '#2b8a3e', '#c2255c', '#1864ab'];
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
  $('preview-status').textContent = `planned (${plan.strategy || 'auto'}); red arcs: active yaw sweeps at each ring's centre range`;
  drawPlan(plan, mission);
  hooks.afterPlan();
}

function sweepTooltip(i, r, j, sw) {
  return `ring ${i + 1} (range ${fmt(r, 0)} m), sweep ${j + 1}: yaw ${fmt(sw.yaw_start_deg, 2)}° → `
    + `${fmt(sw.yaw_end_deg, 2)}°, pitch ${fmt(sw.pitch_deg, 2)}°, HFOV ${fmt(sw.hfov_deg, 2)}°, `
    + `${fmt(sw.sweep_rate_deg_s, 2)}°/s${sw.chain !== undefined ? `, chain ${sw.chain}` : ''}`;
}

// Each ring dashed over the whole admissible sector, each sweep a red arc at the ring's range.
function drawPlan(plan, mission) {
  const planLayer = layers.plan;
  planLayer.clearLayers();
  const ux = mission.uav.x;
  const uy = mission.uav.y;
  const span = mission.search.yaw_span_deg;
  const c = mission.search.yaw_center_deg;
  (plan.rings || []).forEach((ring, i) => {
    const colour = RING_COLOURS[i % RING_COLOURS.length];
    const r = ring.range_m;
    if (!(r > 0)) return;
    const full = span >= 360 ? arcPoints(ux, uy, r, 0, 360, 1) : arcPoints(ux, uy, r, c - span / 2, c + span / 2, 1);
    planLayer.addLayer(L.polyline(full, Object.assign({ color: colour, weight: 1, dashArray: '3 5', opacity: 0.7 }, ignore)));
    (ring.sweeps || []).forEach((sw, j) => {
      const line = L.polyline(arcPoints(ux, uy, r, sw.yaw_start_deg, sw.yaw_end_deg),
        { color: SWEEP_COLOUR, weight: 4, opacity: 0.9, pmIgnore: true, snapIgnore: true });
      line.bindTooltip(sweepTooltip(i, r, j, sw), { sticky: true });
      planLayer.addLayer(line);
    });
  });
}
