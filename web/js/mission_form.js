// The mission form <-> the mission-file object (degrees, metres): name, hover point, yaw
// sector, the advanced search and pod parameters (placeholders: the server's defaults), and
// the yaw sector drawn on the map.
import { $, deg2rad, round2, setValue, tidy } from './util.js';
import { bearingDeg, ccwFromBearing } from './compass.js';
import { state } from './state.js';
import { defaultMission, fieldDefault } from './config.js';
import { clearFieldMarks } from './messages.js';
import { arcPoints, ignore, layers, map, polygonVertices, showPolygon, uavMarker, updatePolygonInfo } from './map.js';
import { schedulePreview } from './plan_preview.js';
import { refreshTemplates } from './templates.js';

// The "advanced" block: [section, key, label]; the placeholder is the served default.
const ADVANCED = [
  ['search', 'target_length_m', 'target length (m)', 'L_tar: the length of the vessel searched for'],
  ['search', 'min_width_fraction', 'least target width in the image', 'γ_w: the target must fill at least this fraction of the image width to be detected'],
  ['search', 'ring_overlap', 'overlap of the search rings', 'η: the fraction by which neighbouring rings overlap'],
  ['search', 'in_view_time_s', 'time each point stays in view (s)', 'T_s: the sweep is slow enough that every point stays this long in the image'],
  ['search', 'pointing_margin_deg', 'pointing margin (°)', 'the pod points this much inside the polygon edges'],
  ['search', 'pitch_max_deg', 'steepest look down (°)', 'the largest pod pitch below the horizon'],
  ['pod', 'hfov_min_deg', 'narrowest view (°)', 'the pod zoom\'s smallest horizontal field of view (HFOV)'],
  ['pod', 'hfov_max_deg', 'widest view (°)', 'the pod zoom\'s largest horizontal field of view (HFOV)'],
  ['pod', 'aspect_ratio', 'image width / height', 'the camera image\'s aspect ratio'],
  ['pod', 'max_rate_deg_s', 'pod turn rate (°/s)', 'the pod\'s largest pitch and yaw rate'],
  ['pod', 'zoom_full_range_s', 'zoom time, widest to narrowest (s)', 'how long the zoom takes across its whole range'],
  ['pod', 'zoom_step_count', 'zoom steps (empty = continuous)', 'a lens with discrete zoom steps: how many'],
];
const FILE_SECTIONS = ['name', 'polygon', 'uav', 'search', 'pod'];

const placeholder = (v) => tidy(v, 4);

export function buildAdvancedFields() {
  const box = $('advanced-fields');
  for (const [sec, key, label, tip] of ADVANCED) {
    const id = `adv-${sec}-${key}`;
    const lab = document.createElement('label');
    lab.htmlFor = id;
    lab.textContent = label;
    lab.title = tip;
    const inp = document.createElement('input');
    inp.type = 'number';
    inp.step = 'any';
    inp.id = id;
    inp.placeholder = placeholder(fieldDefault(sec, key));
    inp.title = tip;
    inp.dataset.field = `${sec}.${key}`;
    inp.addEventListener('input', () => { markDirty(); schedulePreview(); });
    box.append(lab, inp);
  }
}

function readNumber(id, field, errors, { required = true } = {}) {
  const raw = ($(id).value || '').trim();
  if (raw === '') {
    if (required) errors.push({ field, reason: 'expected a number (field is empty or not a number)' });
    return undefined;
  }
  const v = Number(raw);
  if (!isFinite(v)) { errors.push({ field, reason: `expected a finite number, got ${raw}` }); return undefined; }
  return v;
}

// The mission-file object from the editor; errors are client-side checks (field + reason).
export function buildMission() {
  const errors = [];
  const base = state.base || {};
  const m = {};
  for (const [k, v] of Object.entries(base)) {
    if (!FILE_SECTIONS.includes(k)) m[k] = v; // kept, ignored by the planner
  }
  m.name = ($('mission-name').value || '').trim();
  if (!m.name) errors.push({ field: 'name', reason: 'must be a non-empty string' });
  m.polygon = polygonVertices();
  if (m.polygon.length < 3) errors.push({ field: 'polygon', reason: `needs at least 3 vertices, has ${m.polygon.length}` });
  m.uav = {
    x: readNumber('uav-x', 'uav.x', errors), y: readNumber('uav-y', 'uav.y', errors), z: readNumber('uav-z', 'uav.z', errors),
  };
  m.search = Object.assign({}, base.search || {});
  // the form shows the sector's centre as a compass bearing; the mission file keeps it
  // counter-clockwise from +x (east)
  const centre = readNumber('yaw-center', 'search.yaw_center_deg', errors);
  m.search.yaw_center_deg = centre === undefined ? undefined : ccwFromBearing(centre);
  m.search.yaw_span_deg = readNumber('yaw-span', 'search.yaw_span_deg', errors);
  m.pod = Object.assign({}, base.pod || {});
  for (const [sec, key] of ADVANCED) {
    const v = readNumber(`adv-${sec}-${key}`, `${sec}.${key}`, errors, { required: false });
    if (v === undefined) delete m[sec][key]; else m[sec][key] = v;
  }
  if (m.pod.zoom_step_count !== undefined) delete m.pod.zoom_steps_deg;
  return { mission: m, errors };
}

function openPolygon(polygon) {
  let poly = Array.isArray(polygon) ? polygon.filter((p) => Array.isArray(p) && p.length >= 2) : [];
  if (poly.length > 3 && poly[0][0] === poly[poly.length - 1][0] && poly[0][1] === poly[poly.length - 1][1]) {
    poly = poly.slice(0, -1); // closed ring: the editor keeps it open
  }
  return poly;
}

export function loadMissionIntoEditor(mission, { id = null, fit = true } = {}) {
  const defaults = defaultMission();
  state.base = JSON.parse(JSON.stringify(mission || defaults));
  const m = state.base;
  m.uav = m.uav || {};
  m.search = m.search || {};
  m.pod = m.pod || {};
  setValue('mission-name', m.name || 'mission');
  setValue('uav-x', m.uav.x ?? defaults.uav.x);
  setValue('uav-y', m.uav.y ?? defaults.uav.y);
  setValue('uav-z', m.uav.z ?? defaults.uav.z);
  setValue('yaw-center', tidy(bearingDeg(Number(m.search.yaw_center_deg ?? defaults.search.yaw_center_deg)), 10));
  setValue('yaw-span', m.search.yaw_span_deg ?? defaults.search.yaw_span_deg);
  for (const [sec, key] of ADVANCED) setValue(`adv-${sec}-${key}`, m[sec][key]);
  if (Array.isArray(m.pod.zoom_steps_deg)) {
    $('adv-pod-zoom_step_count').placeholder = `${m.pod.zoom_steps_deg.length} explicit steps (from the file)`;
  }
  showPolygon(openPolygon(m.polygon));
  state.missionId = id;
  state.dirty = false;
  clearFieldMarks();
  updateUavMarker();
  updatePolygonInfo();
  updateMissionLabel();
  if (fit) fitToMission();
  schedulePreview({ keepClean: true });
}

function fitToMission() {
  const pts = polygonVertices().map((p) => [p[1], p[0]]);
  const u = uavXY();
  if (u) pts.push([u[1], u[0]]);
  if (pts.length >= 2) map.fitBounds(L.latLngBounds(pts).pad(0.15));
}

function uavXY() {
  const x = Number($('uav-x').value);
  const y = Number($('uav-y').value);
  return ($('uav-x').value.trim() !== '' && $('uav-y').value.trim() !== '' && isFinite(x) && isFinite(y)) ? [x, y] : null;
}

function updateUavMarker() {
  const u = uavXY();
  if (u) uavMarker.setLatLng([u[1], u[0]]);
  drawSector();
}

// ------------------------------------------------------------------ the yaw sector on the map
function sectorRadius() {
  const u = uavXY();
  if (!u) return 1000;
  let r = 300;
  for (const p of polygonVertices()) r = Math.max(r, Math.hypot(p[0] - u[0], p[1] - u[1]));
  if (state.lastPlan) for (const ring of state.lastPlan.rings || []) r = Math.max(r, ring.range_m || 0);
  return r * 1.1;
}

export function drawSector() {
  const sector = layers.sector;
  sector.clearLayers();
  const u = uavXY();
  const c = ccwFromBearing(Number($('yaw-center').value));
  const s = Number($('yaw-span').value);
  if (!u || !isFinite(c) || !isFinite(s) || s <= 0) return;
  const r = sectorRadius();
  const style = Object.assign({ color: '#495057', weight: 1.2, dashArray: '6 6', opacity: 0.8 }, ignore);
  if (s >= 360) {
    sector.addLayer(L.polyline(arcPoints(u[0], u[1], r, 0, 360, 2), style));
    return;
  }
  const a0 = c - s / 2;
  const a1 = c + s / 2;
  const edge = (a) => [u[1] + r * Math.sin(deg2rad(a)), u[0] + r * Math.cos(deg2rad(a))];
  sector.addLayer(L.polyline([[u[1], u[0]], edge(a0)], style));
  sector.addLayer(L.polyline([[u[1], u[0]], edge(a1)], style));
  sector.addLayer(L.polyline(arcPoints(u[0], u[1], r, a0, a1, 1), style));
  sector.addLayer(L.polyline([[u[1], u[0]], edge(c)], Object.assign({}, style, { dashArray: '2 8', opacity: 0.5 })));
}

// ------------------------------------------------------------------ saved or not
export function markDirty() {
  state.dirty = true;
  updateMissionLabel();
}

export function updateMissionLabel() {
  const el = $('mission-id');
  refreshTemplates(false);
  if (!state.missionId) el.textContent = 'not saved';
  else el.textContent = `id ${state.missionId}${state.dirty ? ' · unsaved changes' : ''}`;
  const sel = $('missions');
  if (state.missionId && [...sel.options].some((o) => o.value === state.missionId)) sel.value = state.missionId;
}

// After an edit of the polygon on the map.
export function polygonChanged() {
  drawSector();
  markDirty();
  schedulePreview();
}

export function initMissionForm() {
  uavMarker.on('drag', (e) => {
    const p = e.target.getLatLng();
    setValue('uav-x', round2(p.lng));
    setValue('uav-y', round2(p.lat));
    drawSector();
  });
  uavMarker.on('dragend', () => { markDirty(); schedulePreview(); });
  for (const id of ['uav-x', 'uav-y', 'uav-z', 'yaw-center', 'yaw-span']) {
    $(id).addEventListener('input', () => { updateUavMarker(); markDirty(); schedulePreview(); });
  }
  $('mission-name').addEventListener('input', markDirty);
}
