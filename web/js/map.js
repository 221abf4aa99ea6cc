// The Leaflet map in local metres (L.CRS.Simple: x east -> lng, y north -> lat): the metric
// grid, the layers every view draws into, the UAV marker and the search polygon (Geoman).
// Panes from the bottom: the operator's base image (150, base_layer.js), the plan's
// footprints (350) and the searched area (360) under the overlays (400: grid, polygon, live).
import { $, deg2rad, round2 } from './util.js';
import { state } from './state.js';
import { showMessage } from './messages.js';

// options of every drawn glyph the operator cannot edit
export const ignore = { pmIgnore: true, snapIgnore: true, interactive: false };
export let map = null;
export const layers = { grid: null, sector: null, plan: null, live: null, runPlan: null, searched: null, truth: null };
const LAYER_NAMES = ['grid', 'sector', 'plan', 'runPlan', 'searched', 'live'];
export let uavMarker = null;
let onPolygonChanged = () => {};

function niceStep(span) {
  const raw = span / 8;
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

function gridLabel(lat, lng, text, anchorY) {
  return L.marker([lat, lng], Object.assign({
    icon: L.divIcon({ className: 'grid-label', html: `${text}`, iconSize: [60, 12], iconAnchor: [-2, anchorY] }),
    keyboard: false,
  }, ignore));
}

function drawGrid() {
  const grid = layers.grid;
  grid.clearLayers();
  const b = map.getBounds();
  const step = niceStep(Math.max(b.getEast() - b.getWest(), b.getNorth() - b.getSouth()));
  const style = Object.assign({ color: '#9db4c8', weight: 1, opacity: 0.6 }, ignore);
  const axis = Object.assign({ color: '#51708c', weight: 1.5, opacity: 0.8 }, ignore);
  for (let x = Math.ceil(b.getWest() / step) * step; x <= b.getEast(); x += step) {
    grid.addLayer(L.polyline([[b.getSouth(), x], [b.getNorth(), x]], Math.abs(x) < 1e-9 ? axis : style));
    grid.addLayer(gridLabel(b.getSouth(), x, round2(x), 14));
  }
  for (let y = Math.ceil(b.getSouth() / step) * step; y <= b.getNorth(); y += step) {
    grid.addLayer(L.polyline([[y, b.getWest()], [y, b.getEast()]], Math.abs(y) < 1e-9 ? axis : style));
    grid.addLayer(gridLabel(y, b.getWest(), round2(y), 12));
  }
}

// Points [lat, lng] of an arc around (cx, cy), angles in degrees counter-clockwise from +x.
export function arcPoints(cx, cy, r, a0deg, a1deg, stepDeg = 0.5) {
  const n = Math.max(2, Math.ceil(Math.abs(a1deg - a0deg) / stepDeg) + 1);
  const pts = [];
  for (let i = 0; i < n; i++) {
    const a = deg2rad(a0deg + (a1deg - a0deg) * i / (n - 1));
    pts.push([cy + r * Math.sin(a), cx + r * Math.cos(a)]);
  }
  return pts;
}

// ------------------------------------------------------------------ the search polygon
export function polygonVertices() {
  if (!state.polygonLayer) return [];
  let ll = state.polygonLayer.getLatLngs();
  while (Array.isArray(ll) && ll.length && Array.isArray(ll[0])) ll = ll[0];
  return ll.map((p) => [round2(p.lng), round2(p.lat)]);
}

export function updatePolygonInfo() {
  const v = polygonVertices();
  $('polygon-info').textContent = v.length ? `${v.length} vertices: ${v.map((p) => `(${p[0]}, ${p[1]})`).join(' ')}`
    : 'no polygon: press "draw polygon" and click on the map';
}

function polygonChanged() {
  updatePolygonInfo();
  onPolygonChanged();
}

export function removePolygon() {
  const layer = state.polygonLayer;
  if (!layer) return;
  state.polygonLayer = null;
  layer.off();
  map.removeLayer(layer);
}

export function setPolygonLayer(layer, { silent = false } = {}) {
  if (state.polygonLayer && state.polygonLayer !== layer) removePolygon();
  state.polygonLayer = layer;
  if (layer) {
    layer.on('pm:edit pm:dragend pm:vertexadded pm:vertexremoved pm:markerdragend', polygonChanged);
    layer.on('pm:remove', () => {
      if (state.polygonLayer === layer) state.polygonLayer = null;
      polygonChanged();
    });
  }
  if (!silent) polygonChanged();
}

// A polygon of [x, y] vertices in the editor's style (replaces the current one, silently).
export function showPolygon(vertices) {
  if (map.pm.globalEditModeEnabled()) map.pm.disableGlobalEditMode();
  if (vertices.length) {
    const layer = L.polygon(vertices.map((p) => [Number(p[1]), Number(p[0])]), map.pm.getGlobalOptions().pathOptions);
    layer.addTo(map);
    setPolygonLayer(layer, { silent: true });
  } else {
    removePolygon();
  }
}

function initGeoman() {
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
}

function initPolygonButtons() {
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
    removePolygon();
    polygonChanged();
    showMessage('Polygon cleared.', 'info');
  });
}

// Build the map; `polygonChanged()` is called after every edit of the search polygon.
export function createMap({ polygonChanged: onChange }) {
  onPolygonChanged = onChange;
  map = L.map('map', {
    crs: L.CRS.Simple, minZoom: -8, maxZoom: 6, zoomSnap: 0.25, zoomDelta: 0.5, attributionControl: false,
    doubleClickZoom: false,
  });
  map.fitBounds([[-1500, -1500], [1500, 1500]]);
  L.control.scale({ imperial: false, metric: true, maxWidth: 160 }).addTo(map);
  map.createPane('footprintPane').style.zIndex = 350;
  map.createPane('searchedPane').style.zIndex = 360;
  for (const name of LAYER_NAMES) layers[name] = L.layerGroup([], { pmIgnore: true }).addTo(map);
  layers.truth = L.layerGroup([], { pmIgnore: true }); // shown by the "simulator truth" toggle (map_controls.js)
  uavMarker = L.marker([0, 0], {
    draggable: true, pmIgnore: true, snapIgnore: true, zIndexOffset: 1000, title: 'UAV hover point (drag to move)',
    icon: L.divIcon({ className: 'uav-icon', html: '✈', iconSize: [22, 22], iconAnchor: [11, 11] }),
  }).addTo(map);
  map.on('moveend zoomend resize', drawGrid);
  drawGrid();
  map.on('mousemove', (e) => {
    $('cursor-pos').textContent = `x ${e.latlng.lng.toFixed(1)} m, y ${e.latlng.lat.toFixed(1)} m`;
  });
  initGeoman();
  initPolygonButtons();
  return map;
}
