/* AUSLUN operator console.
 *
 * Plain browser JavaScript (no build step).  Leaflet (L.CRS.Simple: one map unit = one metre,
 * x east -> lng, y north -> lat) and Leaflet-Geoman are vendored under vendor/ by `make web-vendor`.
 * Talks to gcs_server: REST under api/, the live state on ws/state, the 3D scene under viser/.
 * Every API failure ends up in #message (never a silent failure).
 */
(function () {
  'use strict';

  // ------------------------------------------------------------------ small helpers
  const $ = (id) => document.getElementById(id);
  const TOKEN_KEY = 'auslun.token';
  const MODES = ['IDLE', 'SEARCH', 'TRACK_TARGET', 'CONFIRM', 'ACQUIRE_USV', 'GUIDE', 'RECOVER_USV', 'HANDOFF',
    'DONE', 'ABORTED'];
  const MODE_COLOURS = {
    IDLE: '#5b6775', SEARCH: '#1f6feb', TRACK_TARGET: '#8250df', CONFIRM: '#6f42c1', ACQUIRE_USV: '#bf8700',
    GUIDE: '#2e7d32', RECOVER_USV: '#d9480f', HANDOFF: '#00838f', DONE: '#1b5e20', ABORTED: '#b71c1c',
  };
  const RING_COLOURS = ['#0b7285', '#5f3dc4', '#e67700', '#2b8a3e', '#c2255c', '#1864ab'];
  const DEFAULT_MISSION = {
    name: 'console mission',
    uav: { x: 0, y: 0, z: 7.5 },
    search: { yaw_center_deg: 0, yaw_span_deg: 180 },
    pod: {},
  };
  // Parameters of the "advanced" block: [section, key, label, default (placeholder)].
  const ADVANCED = [
    ['search', 'target_length_m', 'target length L_tar (m)', 10],
    ['search', 'min_width_fraction', 'min. width fraction γ_w', 0.1],
    ['search', 'ring_overlap', 'ring overlap η', 0.1],
    ['search', 'in_view_time_s', 'in-view time T_s (s)', 4],
    ['search', 'pointing_margin_deg', 'pointing margin (deg)', 0.25],
    ['search', 'pitch_max_deg', 'max. pitch (deg)', 90],
    ['pod', 'hfov_min_deg', 'HFOV min (deg)', 2.36],
    ['pod', 'hfov_max_deg', 'HFOV max (deg)', 63.49],
    ['pod', 'aspect_ratio', 'aspect ratio (w/h)', 1.7778],
    ['pod', 'max_rate_deg_s', 'slew rate (deg/s)', 20],
    ['pod', 'zoom_full_range_s', 'full zoom time (s)', 4],
    ['pod', 'zoom_step_count', 'zoom steps (empty = continuous)', ''],
  ];

  const fmt = (v, digits = 1, unit = '') => (typeof v === 'number' && isFinite(v)) ? `${v.toFixed(digits)}${unit}` : '–';
  const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
  const round2 = (v) => Math.round(v * 100) / 100;
  const deg2rad = (d) => d * Math.PI / 180;

  // ------------------------------------------------------------------ messages
  function showMessage(text, level = 'info') {
    const el = $('message');
    el.textContent = text;
    el.className = `msg-${level}`;
    el.dataset.level = level;
    el.dataset.time = String(Date.now());
    if (level === 'error') console.warn('[console]', text); // eslint-disable-line no-console
  }

  class ApiError extends Error {
    constructor(status, message, fields) {
      super(message);
      this.status = status;
      this.fields = fields || [];
    }
  }

  // Turn an error response into a sentence that names the field and the reason.
  function describeHttpError(status, body, what) {
    const detail = body && typeof body === 'object' && 'detail' in body ? body.detail : body;
    const fields = [];
    let text;
    if (Array.isArray(detail)) {
      const parts = detail.map((d) => {
        if (d && typeof d === 'object') {
          let field = d.field;
          if (!field && Array.isArray(d.loc)) {
            field = d.loc.filter((p, i) => !(i === 0 && (p === 'body' || p === 'query' || p === 'path'))).join('.');
          }
          field = field || '(request)';
          const reason = d.reason || d.msg || JSON.stringify(d);
          fields.push(field);
          return `${field}: ${reason}`;
        }
        return String(d);
      });
      text = parts.join('; ');
    } else if (detail && typeof detail === 'object') {
      text = JSON.stringify(detail);
    } else {
      text = (detail === undefined || detail === null || detail === '') ? '' : String(detail);
    }
    let head;
    switch (status) {
      case 401:
        head = getToken() ? 'unauthorized (401): the server rejected the operator token; check the token field'
          : 'unauthorized (401): enter the operator token (printed by `auslun serve`, stored in DATA_DIR/token)';
        break;
      case 403: head = 'forbidden (403)'; break;
      case 404: head = 'not found (404)'; break;
      case 409: head = 'refused (409)'; break;
      case 413: head = 'too large (413)'; break;
      case 422: head = 'invalid input (422)'; break;
      default: head = status >= 500 ? `server error (HTTP ${status})` : `HTTP ${status}`;
    }
    return new ApiError(status, `${what} failed: ${head}${text ? ': ' + text : ''}`, fields);
  }

  function getToken() { return ($('token').value || '').trim(); }

  // One fetch wrapper for the whole console.  Throws ApiError with a readable message.
  async function api(method, path, { body, auth = false, form, what } = {}) {
    const label = what || `${method} /${path}`;
    const headers = { Accept: 'application/json' };
    if (auth && getToken()) headers.Authorization = `Bearer ${getToken()}`;
    let payload;
    if (form) {
      payload = form;
    } else if (body !== undefined) {
      headers['Content-Type'] = 'application/json';
      payload = JSON.stringify(body);
    }
    let resp;
    try {
      resp = await fetch(path, { method, headers, body: payload, cache: 'no-store' });
    } catch (err) {
      throw new ApiError(0, `${label} failed: cannot reach the server (${err.message || err})`);
    }
    const ctype = resp.headers.get('content-type') || '';
    let data = null;
    const raw = await resp.text();
    if (ctype.includes('json') && raw) {
      try { data = JSON.parse(raw); } catch (_) { data = raw; }
    } else {
      data = raw;
    }
    if (!resp.ok) throw describeHttpError(resp.status, data, label);
    return data;
  }

  function reportError(err, prefix) {
    const msg = err instanceof ApiError ? err.message : `${prefix || 'error'}: ${err && err.message ? err.message : err}`;
    showMessage(msg, 'error');
    if (err instanceof ApiError && err.fields.length) markFields(err.fields);
  }

  // ------------------------------------------------------------------ field highlighting
  function clearFieldMarks() {
    document.querySelectorAll('.invalid').forEach((el) => el.classList.remove('invalid'));
  }

  // editing a field clears its mark
  document.addEventListener('input', (ev) => {
    if (ev.target && ev.target.classList) ev.target.classList.remove('invalid');
  }, true);

  function markFields(fields) {
    clearFieldMarks();
    for (const f of fields) {
      const base = String(f).replace(/\[\d+\]$/, '').replace(/^mission\./, '');
      const candidates = [base, base.split('.')[0]];
      for (const c of candidates) {
        const el = document.querySelector(`[data-field="${CSS.escape(c)}"]`);
        if (el) { el.classList.add('invalid'); break; }
      }
    }
  }

  // ------------------------------------------------------------------ vendored libraries
  if (typeof window.L === 'undefined' || !window.L.PM) {
    showMessage('The map libraries are missing (web/vendor/): run `make web-vendor` and reload.', 'error');
    return;
  }

  // ------------------------------------------------------------------ state
  const state = {
    base: JSON.parse(JSON.stringify(DEFAULT_MISSION)), // last loaded mission (keeps unknown keys)
    missionId: null,
    templatesFor: undefined,
    dirty: false,
    polygonLayer: null,
    previewSeq: 0,
    previewTimer: null,
    lastPlan: null,
    followId: null,        // run followed by the run panel
    finalRun: null,        // record of the followed run once it ended
    live: null,            // latest websocket state
    modes: [],             // [{t, mode}] of the followed run
    tNow: 0,
    seenEvents: new Set(),
    track: [],
    ws: null,
    wsOpen: false,
    wsRetry: 500,
  };

  // ------------------------------------------------------------------ map
  const map = L.map('map', {
    crs: L.CRS.Simple, minZoom: -8, maxZoom: 6, zoomSnap: 0.25, zoomDelta: 0.5, attributionControl: false,
    doubleClickZoom: false,
  });
  map.fitBounds([[-1500, -1500], [1500, 1500]]);
  L.control.scale({ imperial: false, metric: true, maxWidth: 160 }).addTo(map);

  const ignore = { pmIgnore: true, snapIgnore: true, interactive: false };
  const gridLayer = L.layerGroup([], { pmIgnore: true }).addTo(map);
  const sectorLayer = L.layerGroup([], { pmIgnore: true }).addTo(map);
  const planLayer = L.layerGroup([], { pmIgnore: true }).addTo(map);
  const liveLayer = L.layerGroup([], { pmIgnore: true }).addTo(map);

  const uavMarker = L.marker([0, 0], {
    draggable: true, pmIgnore: true, snapIgnore: true, zIndexOffset: 1000, title: 'UAV hover point (drag to move)',
    icon: L.divIcon({ className: 'uav-icon', html: '✈', iconSize: [22, 22], iconAnchor: [11, 11] }),
  }).addTo(map);

  function niceStep(span) {
    const raw = span / 8;
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }

  function drawGrid() {
    gridLayer.clearLayers();
    const b = map.getBounds();
    const step = niceStep(Math.max(b.getEast() - b.getWest(), b.getNorth() - b.getSouth()));
    const style = Object.assign({ color: '#9db4c8', weight: 1, opacity: 0.6 }, ignore);
    const axis = Object.assign({ color: '#51708c', weight: 1.5, opacity: 0.8 }, ignore);
    for (let x = Math.ceil(b.getWest() / step) * step; x <= b.getEast(); x += step) {
      gridLayer.addLayer(L.polyline([[b.getSouth(), x], [b.getNorth(), x]], Math.abs(x) < 1e-9 ? axis : style));
      gridLayer.addLayer(L.marker([b.getSouth(), x], Object.assign({
        icon: L.divIcon({ className: 'grid-label', html: `${round2(x)}`, iconSize: [60, 12], iconAnchor: [-2, 14] }),
        keyboard: false,
      }, ignore)));
    }
    for (let y = Math.ceil(b.getSouth() / step) * step; y <= b.getNorth(); y += step) {
      gridLayer.addLayer(L.polyline([[y, b.getWest()], [y, b.getEast()]], Math.abs(y) < 1e-9 ? axis : style));
      gridLayer.addLayer(L.marker([y, b.getWest()], Object.assign({
        icon: L.divIcon({ className: 'grid-label', html: `${round2(y)}`, iconSize: [60, 12], iconAnchor: [-2, 12] }),
        keyboard: false,
      }, ignore)));
    }
  }
  map.on('moveend zoomend resize', drawGrid);
  drawGrid();

  map.on('mousemove', (e) => {
    $('cursor-pos').textContent = `x ${e.latlng.lng.toFixed(1)} m, y ${e.latlng.lat.toFixed(1)} m`;
  });

  // Geoman: the search polygon is the only layer it edits.
  map.pm.setGlobalOptions({
    allowSelfIntersection: false,
    snappable: true,
    snapDistance: 12,
    pathOptions: { color: '#0b4f8a', weight: 2, fillColor: '#4dabf7', fillOpacity: 0.12 },
    templineStyle: { color: '#0b4f8a' },
    hintlineStyle: { color: '#0b4f8a', dashArray: [5, 5] },
  });
  map.pm.addControls({
    position: 'topleft', drawMarker: false, drawCircleMarker: false, drawPolyline: false, drawRectangle: true,
    drawPolygon: true, drawCircle: false, drawText: false, editMode: true, dragMode: true, cutPolygon: false,
    removalMode: true, rotateMode: false,
  });

  function polygonVertices() {
    if (!state.polygonLayer) return [];
    let ll = state.polygonLayer.getLatLngs();
    while (Array.isArray(ll) && ll.length && Array.isArray(ll[0])) ll = ll[0];
    return ll.map((p) => [round2(p.lng), round2(p.lat)]);
  }

  function updatePolygonInfo() {
    const v = polygonVertices();
    $('polygon-info').textContent = v.length ? `${v.length} vertices: ${v.map((p) => `(${p[0]}, ${p[1]})`).join(' ')}`
      : 'no polygon: press "draw polygon" and click on the map';
  }

  function onPolygonChanged() {
    updatePolygonInfo();
    drawSector();
    markDirty();
    schedulePreview();
  }

  function setPolygonLayer(layer, { silent = false } = {}) {
    if (state.polygonLayer && state.polygonLayer !== layer) {
      state.polygonLayer.off();
      map.removeLayer(state.polygonLayer);
    }
    state.polygonLayer = layer;
    if (layer) {
      layer.on('pm:edit pm:dragend pm:vertexadded pm:vertexremoved pm:markerdragend', onPolygonChanged);
      layer.on('pm:remove', () => {
        if (state.polygonLayer === layer) state.polygonLayer = null;
        onPolygonChanged();
      });
    }
    if (!silent) onPolygonChanged();
  }

  map.on('pm:create', (e) => {
    if (e.layer instanceof L.Polygon) {
      const replaced = Boolean(state.polygonLayer);
      setPolygonLayer(e.layer);
      showMessage(replaced ? 'New polygon drawn (it replaces the previous one).' : 'Polygon drawn.', 'info');
    } else {
      map.removeLayer(e.layer);
    }
  });
  map.on('pm:drawstart', () => { $('draw-polygon').classList.add('active'); });
  map.on('pm:drawend', () => { $('draw-polygon').classList.remove('active'); });
  map.on('pm:globaleditmodetoggled', (e) => { $('edit-polygon').classList.toggle('active', e.enabled); });

  $('draw-polygon').addEventListener('click', () => {
    if (map.pm.globalDrawModeEnabled()) { map.pm.disableDraw(); return; }
    map.pm.enableDraw('Polygon');
    showMessage('Click on the map to add vertices; click the first vertex (or "Finish") to close the polygon.', 'info');
  });
  $('edit-polygon').addEventListener('click', () => {
    if (!state.polygonLayer) { showMessage('There is no polygon to edit: draw one first.', 'warn'); return; }
    map.pm.toggleGlobalEditMode();
    if (map.pm.globalEditModeEnabled()) {
      showMessage('Edit mode: drag a vertex to move it, drag a mid-point to add one, right-click a vertex to delete it.', 'info');
    }
  });
  $('clear-polygon').addEventListener('click', () => {
    if (!state.polygonLayer) return;
    const layer = state.polygonLayer;
    state.polygonLayer = null;
    layer.off();
    map.removeLayer(layer);
    onPolygonChanged();
    showMessage('Polygon cleared.', 'info');
  });

  // ------------------------------------------------------------------ form <-> mission
  function buildAdvancedFields() {
    const box = $('advanced-fields');
    for (const [sec, key, label, def] of ADVANCED) {
      const id = `adv-${sec}-${key}`;
      const lab = document.createElement('label');
      lab.htmlFor = id;
      lab.textContent = label;
      const inp = document.createElement('input');
      inp.type = 'number';
      inp.step = 'any';
      inp.id = id;
      inp.placeholder = String(def);
      inp.dataset.field = `${sec}.${key}`;
      inp.addEventListener('input', () => { markDirty(); schedulePreview(); });
      box.append(lab, inp);
    }
  }

  function readNumber(id, field, errors, { required = true } = {}) {
    const el = $(id);
    const raw = (el.value || '').trim();
    if (raw === '') {
      if (required) errors.push({ field, reason: 'expected a number (field is empty or not a number)' });
      return undefined;
    }
    const v = Number(raw);
    if (!isFinite(v)) { errors.push({ field, reason: `expected a finite number, got ${raw}` }); return undefined; }
    return v;
  }

  // The mission-file object from the editor; errors are client-side checks (field + reason).
  function buildMission() {
    const errors = [];
    const base = state.base || {};
    const m = {};
    for (const [k, v] of Object.entries(base)) {
      if (!['name', 'polygon', 'uav', 'search', 'pod'].includes(k)) m[k] = v; // kept, ignored by the planner
    }
    m.name = ($('mission-name').value || '').trim();
    if (!m.name) errors.push({ field: 'name', reason: 'must be a non-empty string' });
    m.polygon = polygonVertices();
    if (m.polygon.length < 3) errors.push({ field: 'polygon', reason: `needs at least 3 vertices, has ${m.polygon.length}` });
    m.uav = {
      x: readNumber('uav-x', 'uav.x', errors), y: readNumber('uav-y', 'uav.y', errors), z: readNumber('uav-z', 'uav.z', errors),
    };
    m.search = Object.assign({}, base.search || {});
    m.search.yaw_center_deg = readNumber('yaw-center', 'search.yaw_center_deg', errors);
    m.search.yaw_span_deg = readNumber('yaw-span', 'search.yaw_span_deg', errors);
    m.pod = Object.assign({}, base.pod || {});
    for (const [sec, key] of ADVANCED) {
      const v = readNumber(`adv-${sec}-${key}`, `${sec}.${key}`, errors, { required: false });
      if (v === undefined) delete m[sec][key]; else m[sec][key] = v;
    }
    if (m.pod.zoom_step_count !== undefined) delete m.pod.zoom_steps_deg;
    return { mission: m, errors };
  }

  function setValue(id, v) { $(id).value = (v === undefined || v === null) ? '' : String(v); }

  function loadMissionIntoEditor(mission, { id = null, fit = true } = {}) {
    state.base = JSON.parse(JSON.stringify(mission || DEFAULT_MISSION));
    const m = state.base;
    m.uav = m.uav || {};
    m.search = m.search || {};
    m.pod = m.pod || {};
    setValue('mission-name', m.name || 'mission');
    setValue('uav-x', m.uav.x ?? 0);
    setValue('uav-y', m.uav.y ?? 0);
    setValue('uav-z', m.uav.z ?? 7.5);
    setValue('yaw-center', m.search.yaw_center_deg ?? 0);
    setValue('yaw-span', m.search.yaw_span_deg ?? 180);
    for (const [sec, key] of ADVANCED) setValue(`adv-${sec}-${key}`, m[sec][key]);
    if (Array.isArray(m.pod.zoom_steps_deg)) {
      $('adv-pod-zoom_step_count').placeholder = `${m.pod.zoom_steps_deg.length} explicit steps (from the file)`;
    }
    let poly = Array.isArray(m.polygon) ? m.polygon.filter((p) => Array.isArray(p) && p.length >= 2) : [];
    if (poly.length > 3 && poly[0][0] === poly[poly.length - 1][0] && poly[0][1] === poly[poly.length - 1][1]) {
      poly = poly.slice(0, -1); // closed ring: the editor keeps it open
    }
    if (map.pm.globalEditModeEnabled()) map.pm.disableGlobalEditMode();
    if (poly.length) {
      const layer = L.polygon(poly.map((p) => [Number(p[1]), Number(p[0])]), map.pm.getGlobalOptions().pathOptions);
      layer.addTo(map);
      setPolygonLayer(layer, { silent: true });
    } else if (state.polygonLayer) {
      state.polygonLayer.off();
      map.removeLayer(state.polygonLayer);
      state.polygonLayer = null;
    }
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

  uavMarker.on('drag', (e) => {
    const p = e.target.getLatLng();
    setValue('uav-x', round2(p.lng));
    setValue('uav-y', round2(p.lat));
    drawSector();
  });
  uavMarker.on('dragend', () => { markDirty(); schedulePreview(); });

  function arcPoints(cx, cy, r, a0deg, a1deg, stepDeg = 0.5) {
    const n = Math.max(2, Math.ceil(Math.abs(a1deg - a0deg) / stepDeg) + 1);
    const pts = [];
    for (let i = 0; i < n; i++) {
      const a = deg2rad(a0deg + (a1deg - a0deg) * i / (n - 1));
      pts.push([cy + r * Math.sin(a), cx + r * Math.cos(a)]);
    }
    return pts;
  }

  function sectorRadius() {
    const u = uavXY();
    if (!u) return 1000;
    let r = 300;
    for (const p of polygonVertices()) r = Math.max(r, Math.hypot(p[0] - u[0], p[1] - u[1]));
    if (state.lastPlan) for (const ring of state.lastPlan.rings || []) r = Math.max(r, ring.range_m || 0);
    return r * 1.1;
  }

  function drawSector() {
    sectorLayer.clearLayers();
    const u = uavXY();
    const c = Number($('yaw-center').value);
    const s = Number($('yaw-span').value);
    if (!u || !isFinite(c) || !isFinite(s) || s <= 0) return;
    const r = sectorRadius();
    const style = Object.assign({ color: '#495057', weight: 1.2, dashArray: '6 6', opacity: 0.8 }, ignore);
    if (s >= 360) {
      sectorLayer.addLayer(L.polyline(arcPoints(u[0], u[1], r, 0, 360, 2), style));
      return;
    }
    const a0 = c - s / 2;
    const a1 = c + s / 2;
    const edge = (a) => [u[1] + r * Math.sin(deg2rad(a)), u[0] + r * Math.cos(deg2rad(a))];
    sectorLayer.addLayer(L.polyline([[u[1], u[0]], edge(a0)], style));
    sectorLayer.addLayer(L.polyline([[u[1], u[0]], edge(a1)], style));
    sectorLayer.addLayer(L.polyline(arcPoints(u[0], u[1], r, a0, a1, 1), style));
    sectorLayer.addLayer(L.polyline([[u[1], u[0]], edge(c)], Object.assign({}, style, { dashArray: '2 8', opacity: 0.5 })));
  }

  for (const id of ['uav-x', 'uav-y', 'uav-z', 'yaw-center', 'yaw-span']) {
    $(id).addEventListener('input', () => { updateUavMarker(); markDirty(); schedulePreview(); });
  }
  $('mission-name').addEventListener('input', markDirty);

  function markDirty() {
    state.dirty = true;
    updateMissionLabel();
  }

  function updateMissionLabel() {
    const el = $('mission-id');
    refreshTemplates(false);
    if (!state.missionId) el.textContent = 'not saved';
    else el.textContent = `id ${state.missionId}${state.dirty ? ' · unsaved changes' : ''}`;
    const sel = $('missions');
    if (state.missionId && [...sel.options].some((o) => o.value === state.missionId)) sel.value = state.missionId;
  }

  // ------------------------------------------------------------------ plan preview
  function clearPreview(statusText) {
    for (const id of ['preview-total', 'preview-baseline', 'preview-reduction', 'preview-split', 'preview-coverage',
      'preview-rings']) $(id).textContent = '–';
    $('preview-warnings').innerHTML = '';
    $('preview-status').textContent = statusText;
    planLayer.clearLayers();
    state.lastPlan = null;
  }

  function schedulePreview({ keepClean = false } = {}) {
    if (!keepClean) state.dirty = true;
    clearTimeout(state.previewTimer);
    if (polygonVertices().length >= 3) $('preview-status').textContent = 'planning…';
    state.previewTimer = setTimeout(runPreview, 300);
  }

  async function runPreview() {
    const { mission, errors } = buildMission();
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
    drawSector();
  }

  function drawPlan(plan, mission) {
    planLayer.clearLayers();
    const ux = mission.uav.x;
    const uy = mission.uav.y;
    const span = mission.search.yaw_span_deg;
    const c = mission.search.yaw_center_deg;
    (plan.rings || []).forEach((ring, i) => {
      const colour = RING_COLOURS[i % RING_COLOURS.length];
      const r = ring.range_m;
      if (!(r > 0)) return;
      // the ring over the whole admissible sector, faint
      const full = span >= 360 ? arcPoints(ux, uy, r, 0, 360, 1) : arcPoints(ux, uy, r, c - span / 2, c + span / 2, 1);
      planLayer.addLayer(L.polyline(full, Object.assign({ color: colour, weight: 1, dashArray: '3 5', opacity: 0.7 }, ignore)));
      (ring.sweeps || []).forEach((sw, j) => {
        const line = L.polyline(arcPoints(ux, uy, r, sw.yaw_start_deg, sw.yaw_end_deg),
          { color: '#e03131', weight: 4, opacity: 0.9, pmIgnore: true, snapIgnore: true });
        line.bindTooltip(`ring ${i + 1} (range ${fmt(r, 0)} m), sweep ${j + 1}: yaw ${fmt(sw.yaw_start_deg, 2)}° → `
          + `${fmt(sw.yaw_end_deg, 2)}°, pitch ${fmt(sw.pitch_deg, 2)}°, HFOV ${fmt(sw.hfov_deg, 2)}°, `
          + `${fmt(sw.sweep_rate_deg_s, 2)}°/s${sw.chain !== undefined ? `, chain ${sw.chain}` : ''}`, { sticky: true });
        planLayer.addLayer(line);
      });
    });
  }

  // ------------------------------------------------------------------ missions
  async function refreshMissions() {
    try {
      const list = await api('GET', 'api/missions', { what: 'Listing the missions' });
      const sel = $('missions');
      sel.innerHTML = '<option value="">(choose a saved mission)</option>';
      for (const m of list || []) {
        const o = document.createElement('option');
        o.value = m.id;
        o.textContent = `${m.name} · ${m.id}`;
        sel.append(o);
      }
      updateMissionLabel();
    } catch (err) { reportError(err); }
  }

  async function saveMission() {
    const { mission, errors } = buildMission();
    if (errors.length) {
      markFields(errors.map((e) => e.field));
      showMessage(`Not saved: ${errors.map((e) => `${e.field}: ${e.reason}`).join('; ')}`, 'error');
      return false;
    }
    const updating = Boolean(state.missionId);
    try {
      const rec = updating
        ? await api('PUT', `api/missions/${encodeURIComponent(state.missionId)}`, { body: { mission }, auth: true, what: 'Saving the mission' })
        : await api('POST', 'api/missions', { body: { mission }, auth: true, what: 'Saving the mission' });
      state.base = JSON.parse(JSON.stringify(rec && rec.mission ? rec.mission : mission));
      state.missionId = rec && rec.id ? rec.id : state.missionId;
      state.dirty = false;
      clearFieldMarks();
      await refreshMissions();
      updateMissionLabel();
      showMessage(`Mission "${mission.name}" ${updating ? 'updated' : 'saved'} (id ${state.missionId}).`, 'ok');
      return true;
    } catch (err) {
      if (err.status === 404 && updating) {
        state.missionId = null;
        updateMissionLabel();
        showMessage(`${err.message}. The mission no longer exists on the server; press "save" again to store it as a new one.`, 'error');
      } else {
        reportError(err);
      }
      return false;
    }
  }

  $('save').addEventListener('click', saveMission);
  $('mission-load').addEventListener('click', async () => {
    const id = $('missions').value;
    if (!id) { showMessage('Choose a saved mission in the list first.', 'warn'); return; }
    try {
      const rec = await api('GET', `api/missions/${encodeURIComponent(id)}`, { what: 'Loading the mission' });
      loadMissionIntoEditor(rec.mission, { id: rec.id });
      showMessage(`Mission "${rec.name}" loaded (id ${rec.id}).`, 'ok');
    } catch (err) { reportError(err); }
  });
  $('mission-new').addEventListener('click', () => {
    loadMissionIntoEditor(DEFAULT_MISSION, { fit: false });
    showMessage('New mission: draw its polygon.', 'info');
  });
  $('mission-delete').addEventListener('click', async () => {
    const id = state.missionId || $('missions').value;
    if (!id) { showMessage('No saved mission selected to delete.', 'warn'); return; }
    if (!window.confirm(`Delete mission ${id} from the server?`)) return;
    try {
      await api('DELETE', `api/missions/${encodeURIComponent(id)}`, { auth: true, what: 'Deleting the mission' });
      if (state.missionId === id) { state.missionId = null; state.dirty = true; }
      await refreshMissions();
      updateMissionLabel();
      showMessage(`Mission ${id} deleted (the editor still holds it, unsaved).`, 'ok');
    } catch (err) { reportError(err); }
  });

  // export / import
  $('export').addEventListener('click', () => {
    const { mission, errors } = buildMission();
    if (errors.length) {
      markFields(errors.map((e) => e.field));
      showMessage(`Cannot export: ${errors.map((e) => `${e.field}: ${e.reason}`).join('; ')}`, 'error');
      return;
    }
    // one line per vertex: [x, y]
    const text = JSON.stringify(mission, null, 2).replace(/\[\s+(-?[\d.eE+-]+),\s+(-?[\d.eE+-]+)\s+\]/g, '[$1, $2]');
    const blob = new Blob([text + '\n'], { type: 'application/json' });
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = `${mission.name.replace(/[^A-Za-z0-9_.-]+/g, '_') || 'mission'}.json`;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
    showMessage(`Exported ${a.download}.`, 'ok');
  });

  function isGeoJSON(obj) {
    return obj && typeof obj === 'object' && ['FeatureCollection', 'Feature', 'Polygon', 'MultiPolygon'].includes(obj.type);
  }

  async function importViaServer(file) {
    const params = new URLSearchParams();
    for (const [id, key] of [['origin-lat', 'origin_lat'], ['origin-lon', 'origin_lon'], ['origin-alt', 'origin_alt']]) {
      const v = $(id).value.trim();
      if (v !== '') params.set(key, v);
    }
    const form = new FormData();
    form.append('file', file, file.name);
    const q = params.toString();
    const rec = await api('POST', `api/missions/import${q ? '?' + q : ''}`, { form, auth: true, what: `Importing ${file.name}` });
    loadMissionIntoEditor(rec.mission, { id: rec.id });
    await refreshMissions();
    showMessage(`Imported ${file.name} on the server as mission "${rec.name}" (id ${rec.id}).`, 'ok');
  }

  $('import-file').addEventListener('change', async (ev) => {
    const file = ev.target.files && ev.target.files[0];
    if (!file) return;
    try {
      const ext = (file.name.split('.').pop() || '').toLowerCase();
      if (ext === 'json') {
        let obj;
        try { obj = JSON.parse(await file.text()); } catch (e) {
          throw new Error(`${file.name} is not valid JSON (${e.message})`);
        }
        if (isGeoJSON(obj)) {
          await importViaServer(file);
        } else if (obj && typeof obj === 'object' && Array.isArray(obj.polygon)) {
          loadMissionIntoEditor(obj, { id: null });
          state.dirty = true;
          updateMissionLabel();
          showMessage(`Loaded mission file ${file.name} into the editor (not saved yet).`, 'ok');
        } else {
          throw new Error(`${file.name}: polygon: missing (a mission file needs "polygon": [[x, y], ...])`);
        }
      } else if (ext === 'geojson' || ext === 'kml') {
        await importViaServer(file);
      } else {
        throw new Error(`${file.name}: unsupported file type .${ext} (use .json, .geojson or .kml)`);
      }
    } catch (err) {
      reportError(err, 'Import failed');
    } finally {
      ev.target.value = '';
    }
  });

  // ------------------------------------------------------------------ detector templates
  async function refreshTemplates(force) {
    const id = state.missionId;
    if (!force && id === state.templatesFor) return;
    state.templatesFor = id; // the mission the template panel shows
    let list = [];
    if (id) {
      try {
        list = await api('GET', `api/missions/${encodeURIComponent(id)}/templates`, { what: 'Reading the templates' });
      } catch (err) {
        reportError(err);
      }
    }
    for (const ident of ['target', 'usv']) {
      const t = (list || []).find((x) => x.identity === ident);
      const img = $(`tpl-${ident}-img`);
      const info = $(`tpl-${ident}-info`);
      $(`tpl-${ident}-file`).disabled = !id;
      $(`tpl-${ident}-delete`).disabled = !t;
      if (t) {
        img.src = `api/missions/${encodeURIComponent(id)}/templates/${ident}?v=${t.sha256.slice(0, 12)}`;
        img.hidden = false;
        info.textContent = `${t.width_px}×${t.height_px} px${t.filename ? ' · ' + t.filename : ''}`;
      } else {
        img.removeAttribute('src');
        img.hidden = true;
        info.textContent = id ? 'none' : 'save the mission first';
      }
    }
  }

  for (const ident of ['target', 'usv']) {
    $(`tpl-${ident}-file`).addEventListener('change', async (ev) => {
      const file = ev.target.files && ev.target.files[0];
      if (!file || !state.missionId) return;
      const form = new FormData();
      form.append('file', file, file.name);
      try {
        const t = await api('PUT', `api/missions/${encodeURIComponent(state.missionId)}/templates/${ident}`,
          { form, auth: true, what: `Uploading the ${ident} template` });
        showMessage(`The ${ident} template ${file.name} (${t.width_px}×${t.height_px} px) is stored with mission ${state.missionId}.`, 'ok');
      } catch (err) {
        reportError(err);
      } finally {
        ev.target.value = '';
        await refreshTemplates(true);
      }
    });
    $(`tpl-${ident}-delete`).addEventListener('click', async () => {
      if (!state.missionId) return;
      try {
        await api('DELETE', `api/missions/${encodeURIComponent(state.missionId)}/templates/${ident}`,
          { auth: true, what: `Removing the ${ident} template` });
        showMessage(`The ${ident} template was removed.`, 'ok');
      } catch (err) {
        reportError(err);
      }
      await refreshTemplates(true);
    });
  }

  // ------------------------------------------------------------------ runs
  function activeRunId() {
    if (state.live && state.live.run_id && state.live.status === 'running') return state.live.run_id;
    if (state.followId && !state.finalRun) return state.followId;
    return state.followId || (state.live && state.live.run_id) || null;
  }

  function resetRunView() {
    state.modes = [];
    state.tNow = 0;
    state.finalRun = null;
    state.seenEvents = new Set();
    state.track = [];
    $('events').innerHTML = '';
    liveLayer.clearLayers();
    liveGlyphs = null;
    drawTimeline();
  }

  function followRun(id) {
    if (!id || id === state.followId) return;
    state.followId = id;
    resetRunView();
    $('dl-telemetry').href = `api/runs/${encodeURIComponent(id)}/telemetry.csv`;
    $('dl-events').href = `api/runs/${encodeURIComponent(id)}/events.jsonl`;
    fetchRun(id);
    fetchEventHistory(id);
  }

  // A console opened mid-run (or after it) gets the events it missed from the run's log.
  async function fetchEventHistory(id) {
    try {
      const text = await api('GET', `api/runs/${encodeURIComponent(id)}/events.jsonl`, { what: 'Reading the event log' });
      if (id !== state.followId || typeof text !== 'string') return;
      const events = [];
      for (const line of text.split('\n')) {
        if (!line.trim()) continue;
        try { events.push(JSON.parse(line)); } catch (_) { /* a partial last line */ }
      }
      const known = [...state.seenEvents];
      state.seenEvents = new Set();
      $('events').innerHTML = '';
      addEvents(events.slice(-400));
      // events the stream delivered meanwhile stay in the set (and on top of the list)
      const more = known.filter((k) => !state.seenEvents.has(k)).map((k) => {
        const [t, kind, ...reason] = k.split('|');
        return { t_s: Number(t), kind, reason: reason.join('|') };
      });
      addEvents(more);
    } catch (err) { reportError(err); }
  }

  async function fetchRun(id) {
    try {
      const run = await api('GET', `api/runs/${encodeURIComponent(id)}`, { what: 'Reading the run' });
      if (id !== state.followId) return run;
      applyRunRecord(run);
      return run;
    } catch (err) { reportError(err); return null; }
  }

  function applyRunRecord(run) {
    if (Array.isArray(run.modes) && run.modes.length) {
      const modes = run.modes.filter((m) => m && m.mode).map((m) => ({ t: Number(m.t) || 0, mode: m.mode }));
      if (!modes.length || modes[0].t > 0) modes.unshift({ t: 0, mode: 'IDLE' });
      // keep what the stream added after the record's last transition
      const lastT = modes[modes.length - 1].t;
      for (const m of state.modes) if (m.t > lastT && m.mode !== modes[modes.length - 1].mode) modes.push(m);
      state.modes = modes;
    }
    if (run.snapshot && typeof run.snapshot.t_s === 'number') state.tNow = Math.max(state.tNow, run.snapshot.t_s);
    if (run.status && run.status !== 'running') {
      state.finalRun = run;
      setMode(run.mode || 'UNKNOWN');
    } else if (run.mode && !state.wsOpen) {
      setMode(run.mode);
    }
    updateRunInfo(run.status);
    drawTimeline();
  }

  function updateRunInfo(status) {
    const id = state.followId;
    const st = status || (state.finalRun && state.finalRun.status) || (state.live && state.live.status) || '';
    const outcome = state.finalRun && state.finalRun.outcome ? ` · outcome ${state.finalRun.outcome}` : '';
    $('run-info').textContent = id ? `run ${id} · ${st}${outcome} · t = ${fmt(state.tNow, 1, ' s')}` : 'no run';
  }

  function setMode(mode) {
    const el = $('mode');
    const m = mode || 'UNKNOWN';
    if (el.textContent !== m) {
      el.textContent = m;
      el.className = `mode mode-${MODES.includes(m) ? m : 'UNKNOWN'}`;
    }
    $('recovery-test').classList.toggle('inactive', m !== 'GUIDE');
  }

  $('start').addEventListener('click', async () => {
    const seedRaw = $('seed').value.trim();
    const seed = seedRaw === '' ? 1 : Number(seedRaw);
    if (!Number.isInteger(seed)) {
      markFields(['seed']);
      showMessage(`Not started: seed: expected an integer, got ${seedRaw}`, 'error');
      return;
    }
    let scenario;
    const scRaw = $('scenario').value.trim();
    if (scRaw) {
      try { scenario = JSON.parse(scRaw); } catch (e) {
        $('scenario').classList.add('invalid');
        showMessage(`Not started: scenario: not valid JSON (${e.message})`, 'error');
        return;
      }
      if (!scenario || typeof scenario !== 'object' || Array.isArray(scenario)) {
        $('scenario').classList.add('invalid');
        showMessage('Not started: scenario: expected a JSON object', 'error');
        return;
      }
    }
    if (!state.missionId || state.dirty) {
      showMessage(state.missionId ? 'Saving the changed mission before the start…' : 'Saving the mission before the start…', 'info');
      if (!(await saveMission())) return; // saveMission has shown why
    }
    const body = { mission_id: state.missionId, seed };
    if (scenario) body.scenario = scenario;
    try {
      const run = await api('POST', 'api/runs', { body, auth: true, what: 'Starting the run' });
      state.followId = null;
      followRun(run.id);
      setMode(run.mode || 'IDLE');
      showMessage(`Run ${run.id} started (mission ${state.missionId}, seed ${seed}).`, 'ok');
    } catch (err) {
      reportError(err);
      if (err.status === 409) {
        const m = /active:\s*([A-Za-z0-9_-]+)/.exec(err.message);
        if (m) followRun(m[1]);
      }
    }
  });

  $('abort').addEventListener('click', async () => {
    const id = activeRunId();
    if (!id) { showMessage('Abort refused: there is no run to abort.', 'error'); return; }
    try {
      const res = await api('POST', `api/runs/${encodeURIComponent(id)}/abort`, { auth: true, what: 'Aborting the run' });
      showMessage(`Abort sent to run ${id}.`, 'ok');
      if (res && res.mode === 'ABORTED') setMode('ABORTED');
      followRun(id);
      setTimeout(() => fetchRun(id), 300);
    } catch (err) { reportError(err); }
  });

  $('recovery-test').addEventListener('click', async () => {
    const id = activeRunId();
    if (!id) { showMessage('Recovery test refused: there is no active run (start one first).', 'error'); return; }
    const raw = $('recovery-duration').value.trim();
    const duration = Number(raw);
    if (raw === '' || !isFinite(duration) || duration <= 0) {
      markFields(['duration_s']);
      showMessage(`Recovery test not sent: duration_s: expected a number > 0, got "${raw}"`, 'error');
      return;
    }
    try {
      await api('POST', `api/runs/${encodeURIComponent(id)}/recovery-test`, {
        body: { duration_s: duration }, auth: true, what: 'Recovery test',
      });
      showMessage(`Recovery test accepted: forced USV visual loss of ${duration} s on run ${id}.`, 'ok');
    } catch (err) { reportError(err); }
  });

  // ------------------------------------------------------------------ timeline
  function drawTimeline() {
    const cv = $('timeline');
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(50, Math.round(cv.clientWidth * dpr));
    const h = Math.max(20, Math.round(cv.clientHeight * dpr));
    if (cv.width !== w) cv.width = w;
    if (cv.height !== h) cv.height = h;
    const ctx = cv.getContext('2d');
    ctx.clearRect(0, 0, w, h);
    const modes = state.modes;
    const legend = $('timeline-legend');
    if (!modes.length) { legend.textContent = ''; return; }
    const lastT = modes[modes.length - 1].t;
    let tEnd = Math.max(state.tNow, lastT, 1e-6);
    // the current (or final) mode always gets a visible band
    if (tEnd - lastT < 0.03 * tEnd) tEnd = lastT + Math.max(0.03 * lastT, 0.5);
    ctx.font = `${11 * dpr}px sans-serif`;
    ctx.textBaseline = 'middle';
    for (let i = 0; i < modes.length; i++) {
      const t0 = modes[i].t;
      const t1 = i + 1 < modes.length ? modes[i + 1].t : tEnd;
      const x0 = Math.floor(w * t0 / tEnd);
      const x1 = Math.max(x0 + 1, Math.ceil(w * t1 / tEnd));
      ctx.fillStyle = MODE_COLOURS[modes[i].mode] || '#444';
      ctx.fillRect(x0, 0, x1 - x0, h - 12 * dpr);
      const label = modes[i].mode;
      if (ctx.measureText(label).width + 6 * dpr < x1 - x0) {
        ctx.fillStyle = '#fff';
        ctx.fillText(label, x0 + 3 * dpr, (h - 12 * dpr) / 2);
      }
    }
    ctx.fillStyle = '#555';
    ctx.textBaseline = 'bottom';
    ctx.fillText('0 s', 2, h);
    const endTxt = `${tEnd.toFixed(0)} s`;
    ctx.fillText(endTxt, w - ctx.measureText(endTxt).width - 2, h);
    const seen = [...new Set(modes.map((m) => m.mode))];
    legend.innerHTML = seen.map((m) => `<span><i style="background:${MODE_COLOURS[m] || '#444'}"></i>${esc(m)}</span>`).join('');
  }
  window.addEventListener('resize', drawTimeline);

  // ------------------------------------------------------------------ live state
  let liveGlyphs = null;

  function ellipsePoints(e) {
    const [a, b] = Array.isArray(e.ellipse_m) ? e.ellipse_m : [e.sigma_xy_m || 0, e.sigma_xy_m || 0];
    const phi = deg2rad(e.ellipse_angle_deg || 0);
    const pts = [];
    for (let i = 0; i <= 48; i++) {
      const t = 2 * Math.PI * i / 48;
      const x = e.x_m + a * Math.cos(t) * Math.cos(phi) - b * Math.sin(t) * Math.sin(phi);
      const y = e.y_m + a * Math.cos(t) * Math.sin(phi) + b * Math.sin(t) * Math.cos(phi);
      pts.push([y, x]);
    }
    return pts;
  }

  function ensureGlyphs() {
    if (liveGlyphs) return liveGlyphs;
    const o = (extra) => Object.assign({}, ignore, extra);
    liveGlyphs = {
      podAxis: L.polyline([], o({ color: '#f08c00', weight: 2, dashArray: '8 4' })),
      podFov: L.polygon([], o({ color: '#f08c00', weight: 1, fillOpacity: 0.08 })),
      track: L.polyline([], o({ color: '#1971c2', weight: 2, opacity: 0.6 })),
      usvEll: L.polygon([], o({ color: '#1971c2', weight: 1, fillOpacity: 0.15 })),
      usv: L.circleMarker([0, 0], o({ radius: 6, color: '#1971c2', fillColor: '#4dabf7', fillOpacity: 1, interactive: true })),
      tgtEll: L.polygon([], o({ color: '#c92a2a', weight: 1, fillOpacity: 0.15 })),
      tgt: L.circleMarker([0, 0], o({ radius: 6, color: '#c92a2a', fillColor: '#ff8787', fillOpacity: 1, interactive: true })),
      nav: L.polyline([], o({ color: '#2b8a3e', weight: 3 })),
      tgtTruth: L.circleMarker([0, 0], o({ radius: 4, color: '#495057', weight: 1.5, fill: false, dashArray: '2 2' })),
      usvTruth: L.circleMarker([0, 0], o({ radius: 4, color: '#495057', weight: 1.5, fill: false, dashArray: '2 2' })),
    };
    liveGlyphs.usv.bindTooltip('USV estimate');
    liveGlyphs.tgt.bindTooltip('target estimate');
    for (const g of Object.values(liveGlyphs)) liveLayer.addLayer(g);
    return liveGlyphs;
  }

  function show(layer, on) {
    if (on && !liveLayer.hasLayer(layer)) liveLayer.addLayer(layer);
    if (!on && liveLayer.hasLayer(layer)) liveLayer.removeLayer(layer);
  }

  function drawLive(s) {
    const g = ensureGlyphs();
    const uav = s.uav && isFinite(s.uav.x_m) ? [s.uav.x_m, s.uav.y_m, s.uav.z_m] : null;
    if (uav && s.pod && isFinite(s.pod.yaw_deg)) {
      const pitch = s.pod.pitch_deg;
      const range = pitch > 0.02 ? Math.min(8000, uav[2] / Math.tan(deg2rad(pitch))) : 8000;
      const yaw = s.pod.yaw_deg;
      const half = (s.pod.hfov_deg || 0) / 2;
      const at = (a) => [uav[1] + range * Math.sin(deg2rad(a)), uav[0] + range * Math.cos(deg2rad(a))];
      g.podAxis.setLatLngs([[uav[1], uav[0]], at(yaw)]);
      g.podFov.setLatLngs([[uav[1], uav[0]], at(yaw - half), at(yaw + half)]);
      show(g.podAxis, true); show(g.podFov, true);
    } else { show(g.podAxis, false); show(g.podFov, false); }
    const t = s.target;
    if (t && isFinite(t.x_m)) {
      g.tgt.setLatLng([t.y_m, t.x_m]);
      g.tgtEll.setLatLngs(ellipsePoints(t));
      g.tgt.setTooltipContent(`target (${fmt(t.x_m)}, ${fmt(t.y_m)}) m, σ ${fmt(t.sigma_xy_m, 2)} m`);
      show(g.tgt, true); show(g.tgtEll, true);
    } else { show(g.tgt, false); show(g.tgtEll, false); }
    const u = s.usv;
    if (u && isFinite(u.x_m)) {
      g.usv.setLatLng([u.y_m, u.x_m]);
      g.usvEll.setLatLngs(ellipsePoints(u));
      g.usv.setTooltipContent(`USV (${fmt(u.x_m)}, ${fmt(u.y_m)}) m, σ ${fmt(u.sigma_xy_m, 2)} m`);
      const last = state.track[state.track.length - 1];
      if (!last || Math.hypot(last[0] - u.y_m, last[1] - u.x_m) > 1) {
        state.track.push([u.y_m, u.x_m]);
        if (state.track.length > 5000) state.track.splice(0, state.track.length - 5000);
        g.track.setLatLngs(state.track);
      }
      show(g.usv, true); show(g.usvEll, true); show(g.track, true);
      const n = s.navigation;
      if (n && isFinite(n.heading_deg) && isFinite(n.distance_m)) {
        const h = deg2rad(n.heading_deg);
        g.nav.setLatLngs([[u.y_m, u.x_m], [u.y_m + n.distance_m * Math.sin(h), u.x_m + n.distance_m * Math.cos(h)]]);
        show(g.nav, true);
      } else show(g.nav, false);
    } else { show(g.usv, false); show(g.usvEll, false); show(g.nav, false); }
    // simulated runs carry the truth: hollow grey circles
    const truth = s.truth || {};
    for (const [key, glyph] of [['target_xy_m', g.tgtTruth], ['usv_xy_m', g.usvTruth]]) {
      const p = truth[key];
      const on = Array.isArray(p) && p.length >= 2 && isFinite(p[0]) && isFinite(p[1]);
      if (on) glyph.setLatLng([p[1], p[0]]);
      show(glyph, on);
    }
  }

  function addEvents(events) {
    const list = $('events');
    for (const e of events || []) {
      const key = `${e.t_s}|${e.kind}|${e.reason}`;
      if (state.seenEvents.has(key)) continue;
      state.seenEvents.add(key);
      const li = document.createElement('li');
      li.className = `kind-${String(e.kind).replace(/[^A-Za-z0-9_-]/g, '')}`;
      li.innerHTML = `<span class="t">${esc(fmt(Number(e.t_s), 1, ' s'))}</span><span class="k">${esc(e.kind)}</span>${esc(e.reason ?? '')}`;
      list.prepend(li);
    }
    while (list.children.length > 500) list.lastChild.remove();
  }

  // truth is in the state of a simulated run only: the estimate error is shown when it is known
  function estimateText(e, truthXY) {
    if (!e) return '–';
    const ell = Array.isArray(e.ellipse_m) ? `, 1σ ellipse ${fmt(e.ellipse_m[0], 1)} × ${fmt(e.ellipse_m[1], 1)} m @ ${fmt(e.ellipse_angle_deg, 0)}°` : '';
    const err = Array.isArray(truthXY) && truthXY.length >= 2
      ? `, error ${fmt(Math.hypot(e.x_m - truthXY[0], e.y_m - truthXY[1]), 2)} m (sim truth)` : '';
    return `(${fmt(e.x_m)}, ${fmt(e.y_m)}) m, σ ${fmt(e.sigma_xy_m, 2)} m${err}${ell}`;
  }

  function applyState(s) {
    const prev = state.live;
    state.live = s;
    if (s.run_id && s.run_id !== state.followId) {
      followRun(s.run_id);
    }
    const sameRun = s.run_id && s.run_id === state.followId;
    if (sameRun && typeof s.t_s === 'number') state.tNow = Math.max(s.t_s, sameRun ? state.tNow : 0);
    // mode label: the live mode while running; afterwards the run's final mode
    if (s.status === 'running' && s.mode) {
      state.finalRun = null;
      setMode(s.mode);
      const last = state.modes[state.modes.length - 1];
      if (!last) state.modes.push({ t: 0, mode: 'IDLE' });
      if (!last || last.mode !== s.mode) state.modes.push({ t: s.t_s || 0, mode: s.mode });
    } else if (s.mode && s.mode !== 'IDLE') {
      setMode(s.mode);
    } else if (state.finalRun) {
      setMode(state.finalRun.mode);
    } else if (!state.followId) {
      setMode(s.mode || 'IDLE');
    }
    if (s.status !== 'running' && state.followId && !state.finalRun) {
      // the run ended (or the stream no longer carries it): read its final record, at most once a second
      const now = Date.now();
      if (!state.lastFinalFetch || now - state.lastFinalFetch > 1000 || (prev && prev.status === 'running')) {
        state.lastFinalFetch = now;
        fetchRun(state.followId);
      }
    }
    $('live-t').textContent = fmt(s.t_s, 1, ' s');
    const prog = typeof s.plan_progress === 'number' ? Math.max(0, Math.min(1, s.plan_progress)) : 0;
    $('live-progress').value = prog;
    $('live-progress-txt').textContent = typeof s.plan_progress === 'number' ? `${(100 * prog).toFixed(0)} %` : '';
    $('live-pod').textContent = s.pod ? `${fmt(s.pod.pitch_deg, 2)}° / ${fmt(s.pod.yaw_deg, 2)}° / ${fmt(s.pod.hfov_deg, 2)}°` : '–';
    const truth = s.truth || {};
    $('live-target').textContent = estimateText(s.target, truth.target_xy_m);
    $('live-usv').textContent = estimateText(s.usv, truth.usv_xy_m);
    $('live-distance').textContent = fmt(s.usv_target_distance_m, 1, ' m');
    $('live-nav').textContent = s.navigation
      ? `heading ${fmt(s.navigation.heading_deg, 1)}° ± ${fmt(s.navigation.heading_sigma_deg, 1)}°, ${fmt(s.navigation.distance_m, 1)} m`
      : '–';
    // a MAVLink run says whether the UAV link is alive and how many frames it has stepped on
    $('live-link').textContent = s.link
      ? `MAVLink ${s.link.ok === false ? 'LOST (pod held, estimates stale)' : 'alive'} · ${s.link.frames} frames`
      : (s.run_id ? 'embedded simulator' : '–');
    $('live-link').classList.toggle('invalid', Boolean(s.link && s.link.ok === false));
    if (sameRun || !s.run_id) addEvents(s.events);
    drawLive(s);
    updateRunInfo(s.status === 'running' ? 'running' : undefined);
    if (!drawTimeline.pending) {
      drawTimeline.pending = true;
      requestAnimationFrame(() => { drawTimeline.pending = false; drawTimeline(); });
    }
  }

  function setPill(id, text, ok) {
    const el = $(id);
    el.textContent = text;
    el.className = `pill ${ok ? 'ok' : 'bad'}`;
  }

  function connectWs() {
    const url = new URL('ws/state', document.baseURI);
    url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
    let ws;
    try { ws = new WebSocket(url.toString()); } catch (err) {
      setPill('ws-status', 'stream: error', false);
      showMessage(`Live stream: cannot open ${url} (${err.message})`, 'error');
      setTimeout(connectWs, state.wsRetry);
      return;
    }
    state.ws = ws;
    ws.onopen = () => {
      state.wsOpen = true;
      state.wsRetry = 500;
      setPill('ws-status', 'stream: live', true);
    };
    ws.onmessage = (ev) => {
      let msg;
      try { msg = JSON.parse(ev.data); } catch (_) { return; }
      if (msg && (msg.type === 'state' || msg.type === undefined)) applyState(msg);
      else if (msg && msg.type === 'error') showMessage(`Live stream: ${msg.detail || msg.message || JSON.stringify(msg)}`, 'error');
    };
    ws.onclose = () => {
      const was = state.wsOpen;
      state.wsOpen = false;
      setPill('ws-status', 'stream: reconnecting', false);
      if (was) showMessage('Live stream lost; reconnecting (the run panel polls the server meanwhile).', 'warn');
      state.wsRetry = Math.min(5000, state.wsRetry * 2);
      setTimeout(connectWs, state.wsRetry);
    };
    ws.onerror = () => { /* onclose follows and reports */ };
  }

  // Without the stream, poll the followed run so the mode stays right.
  setInterval(() => {
    if (!state.wsOpen && state.followId && !state.finalRun) fetchRun(state.followId);
  }, 1000);

  async function checkHealth() {
    try {
      const h = await api('GET', 'api/health', { what: 'Health check' });
      const v = h.vehicle;
      const link = h.link === 'mavlink' && v
        ? ` · MAVLink ${v.device}: ${v.ready ? 'vehicle ready' : 'waiting (' + v.missing.join('; ') + ')'}`
        : (h.link ? ` · link ${h.link}` : '');
      setPill('server-status', `server ${h.status}${h.version ? ' · v' + h.version : ''}${link}`,
        h.status === 'ok' && (!v || v.ready));
      return true;
    } catch (err) {
      setPill('server-status', 'server: unreachable', false);
      return false;
    }
  }

  // The scene is proxied by the server under viser/; until it answers, say so and look again.
  async function initViser(attempt = 0) {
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

  // ------------------------------------------------------------------ token
  const tokenEl = $('token');
  try { tokenEl.value = localStorage.getItem(TOKEN_KEY) || ''; } catch (_) { /* storage disabled */ }
  tokenEl.addEventListener('input', () => {
    try { localStorage.setItem(TOKEN_KEY, tokenEl.value.trim()); } catch (_) { /* storage disabled */ }
  });
  $('token-show').addEventListener('click', () => {
    tokenEl.type = tokenEl.type === 'password' ? 'text' : 'password';
    $('token-show').textContent = tokenEl.type === 'password' ? 'show' : 'hide';
  });

  // ------------------------------------------------------------------ start-up
  buildAdvancedFields();
  loadMissionIntoEditor(DEFAULT_MISSION, { fit: false });
  updatePolygonInfo();
  setMode('IDLE');
  (async () => {
    const ok = await checkHealth();
    if (!ok) showMessage('The server does not answer GET /api/health: is `auslun serve` running?', 'error');
    else if (!getToken()) showMessage('Enter the operator token (top right) to save missions and control runs.', 'info');
    refreshMissions();
    try {
      const runs = await api('GET', 'api/runs', { what: 'Listing the runs' });
      const active = (runs || []).filter((r) => r.status === 'running').pop();
      if (active) followRun(active.id);
    } catch (err) { reportError(err); }
  })();
  connectWs();
  setInterval(checkHealth, 15000);
  setTimeout(initViser, 200);

  // for debugging from the devtools console
  window.auslun = { state, map, buildMission, api };
})();
