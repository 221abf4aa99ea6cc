// The map's own controls, drawn over it (Leaflet controls: they never push the page layout):
// a north arrow, the toggles "follow USV" and "simulator truth", the legend of every symbol
// the map draws (with the searched-so-far figure of the followed run), the base image (see
// base_layer.js).  The metric scale bar is map.js's L.control.scale.  A control keeps its
// size: what it opens is a panel laid over the map beside it, so no other control moves.
import { esc } from './util.js';
import { layers, map } from './map.js';
import { baseLayerControl } from './base_layer.js';
import { control, panelToggle } from './map_panel.js';

// what the operator chose on the map
export const mapPrefs = { followUsv: false, showTruth: true };
const els = { truth: null, truthNote: null, follow: null, searched: null };
let lastUsv = null;

// ------------------------------------------------------------------ north arrow
function northArrow(div) {
  div.id = 'north-arrow';
  div.classList.add('auslun-north');
  div.title = 'north is up: the local frame\'s +y axis (true north at the mission origin)';
  div.innerHTML = '<svg width="30" height="38" viewBox="0 0 30 38" aria-label="north arrow">'
    + '<text x="15" y="11" text-anchor="middle" font-size="11" font-weight="700">N</text>'
    + '<path d="M15 13 L22 35 L15 30 L8 35 Z" fill="#1d2733"/>'
    + '<path d="M15 13 L15 30 L8 35 Z" fill="#fff" stroke="#1d2733" stroke-width="0.8"/></svg>';
}

// ------------------------------------------------------------------ toggles
function toggles(div) {
  div.id = 'map-toggles';
  div.classList.add('auslun-toggles');
  div.innerHTML = '<label title="keep the USV estimate in view (the map pans when it nears the edge)">'
    + '<input id="follow-usv" type="checkbox"> follow USV</label>'
    + '<label title="the simulator\'s true target and USV positions: known to the simulator only, never to the GCS">'
    + '<input id="show-truth" type="checkbox" checked> simulator truth</label>'
    + '<div id="truth-note" class="auslun-note">no truth in this run</div>';
  els.follow = div.querySelector('#follow-usv');
  els.truth = div.querySelector('#show-truth');
  els.truthNote = div.querySelector('#truth-note');
  els.follow.addEventListener('change', () => {
    mapPrefs.followUsv = els.follow.checked;
    if (mapPrefs.followUsv && lastUsv) keepInView(lastUsv, true);
  });
  els.truth.addEventListener('change', () => {
    mapPrefs.showTruth = els.truth.checked;
    applyTruth();
  });
}

function applyTruth() {
  const on = mapPrefs.showTruth;
  if (on && !map.hasLayer(layers.truth)) layers.truth.addTo(map);
  if (!on && map.hasLayer(layers.truth)) map.removeLayer(layers.truth);
}

// Whether the followed run carries simulator truth (simulated runs do; a real link does not).
export function setTruthAvailable(available) {
  if (!els.truthNote) return;
  els.truthNote.style.visibility = available ? 'hidden' : 'visible'; // its line stays: nothing moves
  els.truth.parentElement.classList.toggle('auslun-unavailable', !available);
}

// Follow USV: pan when the estimate leaves the inner part of the view.
function keepInView(latlng, force = false) {
  const inner = map.getBounds().pad(-0.2);
  if (force || !inner.contains(latlng)) map.panTo(latlng, { animate: true, duration: 0.3 });
}

export function followUsv(u) {
  lastUsv = u && isFinite(u.x_m) && isFinite(u.y_m) ? L.latLng(u.y_m, u.x_m) : null;
  if (mapPrefs.followUsv && lastUsv) keepInView(lastUsv);
}

// ------------------------------------------------------------------ legend
const svg = (body) => `<svg width="30" height="14" viewBox="0 0 30 14" aria-hidden="true">${body}</svg>`;
const line = (c, w, dash = '', op = 1) => svg(`<line x1="2" y1="7" x2="28" y2="7" stroke="${c}" stroke-width="${w}" `
  + `stroke-opacity="${op}" ${dash ? `stroke-dasharray="${dash}"` : ''}/>`);
const area = (c, fill, op, dash = '', w = 1) => svg(`<rect x="2" y="2" width="26" height="10" rx="1" fill="${fill}" `
  + `fill-opacity="${op}" stroke="${c}" stroke-width="${w}" ${dash ? `stroke-dasharray="${dash}"` : ''}/>`);
const dot = (c, fill, r = 5, dash = '') => svg(`<circle cx="15" cy="7" r="${r}" stroke="${c}" stroke-width="1.5" `
  + `fill="${fill}" ${dash ? `stroke-dasharray="${dash}"` : ''}/>`);

const SEARCHED = '#2f9e44'; // footprints.js's SEARCHED_COLOUR

// Every symbol the map draws, in the order of the layers (the colours are the drawing modules').
export const LEGEND = [
  ['uav', svg('<text x="15" y="12" text-anchor="middle" font-size="13">✈</text>'), 'UAV hover point'],
  ['polygon', area('#0b4f8a', '#4dabf7', 0.12, '', 2), 'search polygon'],
  ['sector', line('#495057', 1.2, '6 6', 0.8), 'admissible yaw sector'],
  ['footprint', svg('<rect x="2" y="2" width="8" height="10" fill="#0b7285" fill-opacity=".3" stroke="#0b7285"/>'
    + '<rect x="11" y="2" width="8" height="10" fill="#5f3dc4" fill-opacity=".3" stroke="#5f3dc4"/>'
    + '<rect x="20" y="2" width="8" height="10" fill="#e67700" fill-opacity=".3" stroke="#e67700"/>'),
  'sweep footprint, by ring (image band)'],
  ['sweep', line('#e03131', 2.5), 'sweep: optical axis path'],
  ['run-footprint', area('#0b7285', 'none', 0, '4 3'), 'footprint of the running plan'],
  ['searched', area(SEARCHED, SEARCHED, 0.35, '', 0), 'searched so far'],
  ['searched-earlier', area(SEARCHED, SEARCHED, 0.12, '', 0), 'searched in an earlier pass'],
  ['pod', svg('<path d="M2 7 L28 2 L28 12 Z" fill="#f08c00" fill-opacity=".15" stroke="#f08c00"/>'
    + '<line x1="2" y1="7" x2="28" y2="7" stroke="#f08c00" stroke-width="2" stroke-dasharray="5 3"/>'),
  'pod line of sight, HFOV'],
  ['target', dot('#c92a2a', '#ff8787'), 'target estimate'],
  ['target-ellipse', area('#c92a2a', '#c92a2a', 0.15), '1σ ellipse (dashed: predicted)'],
  ['usv', dot('#1971c2', '#4dabf7'), 'USV estimate, 1σ ellipse'],
  ['track', line('#1971c2', 2, '', 0.6), 'USV track'],
  ['nav', line('#2b8a3e', 3), 'USV command (heading, distance)'],
  ['intercept', dot('#2b8a3e', 'none', 4), 'intercept point, 1σ circle'],
  ['truth', dot('#495057', 'none', 4, '2 2'), 'simulator truth (unknown to the GCS)'],
  ['grid', line('#9db4c8', 1), 'grid, local metres'],
  ['base', area('#868e96', '#ced4da', 0.8), 'base image (operator\'s file)'],
];

function legend(div) {
  div.id = 'map-legend';
  div.classList.add('auslun-legend');
  const rows = LEGEND.map(([key, sym, text]) => `<li data-symbol="${key}">${sym}<span>${esc(text)}</span></li>`).join('');
  div.innerHTML = '<button id="legend-toggle" type="button" class="auslun-btn">legend</button>'
    + '<span id="searched-status" class="auslun-note" data-segment="" data-fraction="">searched: no run</span>'
    + `<div id="legend-panel" class="auslun-ctl auslun-panel auslun-panel-up" hidden><ul>${rows}</ul>`
    + '<div class="auslun-note">bearings and headings: ° true, clockwise from north</div></div>';
  els.searched = div.querySelector('#searched-status');
  panelToggle(div.querySelector('#legend-toggle'), div.querySelector('#legend-panel'));
}

// The followed run's searched-so-far figure: {segment, fraction, total, pass, text} or null.
export function setSearchedStatus(st) {
  const el = els.searched;
  if (!el) return;
  el.dataset.segment = st ? String(st.segment) : '';
  el.dataset.fraction = st ? String(st.fraction) : '';
  el.dataset.total = st ? String(st.total) : '';
  el.textContent = st ? `searched: ${st.text}` : 'searched: no run';
}

export function initMapControls() {
  control('topright', northArrow).addTo(map);
  control('topright', toggles).addTo(map);
  baseLayerControl().addTo(map);
  control('bottomleft', legend).addTo(map);
  applyTruth();
}
