// The live state on the map: the pod's line of sight and HFOV wedge, the target and USV
// estimates with their 1σ ellipses (dashed when predicted out of view; the target's tooltip
// says whether it moves), the USV track, the navigation vector, the searched area
// (footprints.js) and, in a simulated run, the truth as labelled hollow grey circles (its own
// layer, shown by the "simulator truth" toggle).  Headings and courses are shown as compass
// bearings (° true); the state keeps the core's angles (CCW from east).  The glyphs are made
// once per run and then moved.
import { deg2rad, fmt } from './util.js';
import { state } from './state.js';
import { ignore, layers } from './map.js';
import { movingText } from './live_panel.js';
import { bearingText, courseText } from './compass.js';
import { drawRunCoverage, resetRunCoverage } from './footprints.js';
import { followUsv, setTruthAvailable } from './map_controls.js';

const MAX_RANGE_M = 8000; // the line of sight at or above the horizon is drawn this long
let glyphs = null;
const TRUTH = ['tgtTruth', 'usvTruth']; // the glyphs of the truth layer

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
  if (glyphs) return glyphs;
  const o = (extra) => Object.assign({}, ignore, extra);
  glyphs = {
    podAxis: L.polyline([], o({ color: '#f08c00', weight: 2, dashArray: '8 4', interactive: true })),
    podFov: L.polygon([], o({ color: '#f08c00', weight: 1, fillOpacity: 0.08 })),
    track: L.polyline([], o({ color: '#1971c2', weight: 2, opacity: 0.6 })),
    usvEll: L.polygon([], o({ color: '#1971c2', weight: 1, fillOpacity: 0.15 })),
    usv: L.circleMarker([0, 0], o({ radius: 6, color: '#1971c2', fillColor: '#4dabf7', fillOpacity: 1, interactive: true,
      className: 'auslun-usv' })),
    tgtEll: L.polygon([], o({ color: '#c92a2a', weight: 1, fillOpacity: 0.15 })),
    tgt: L.circleMarker([0, 0], o({ radius: 6, color: '#c92a2a', fillColor: '#ff8787', fillOpacity: 1, interactive: true })),
    nav: L.polyline([], o({ color: '#2b8a3e', weight: 3, interactive: true })),
    // where the USV at cruise speed meets a moving target, with a 1σ circle
    icpt: L.circleMarker([0, 0], o({ radius: 5, color: '#2b8a3e', weight: 2, fill: false, interactive: true })),
    icptSigma: L.circle([0, 0], o({ radius: 1, color: '#2b8a3e', weight: 1, dashArray: '4 3', fill: false })),
    tgtTruth: L.circleMarker([0, 0], o({ radius: 4, color: '#495057', weight: 1.5, fill: false, dashArray: '2 2',
      className: 'auslun-truth' })),
    usvTruth: L.circleMarker([0, 0], o({ radius: 4, color: '#495057', weight: 1.5, fill: false, dashArray: '2 2',
      className: 'auslun-truth' })),
  };
  glyphs.usv.bindTooltip('USV estimate');
  glyphs.tgt.bindTooltip('target estimate');
  glyphs.icpt.bindTooltip('intercept point');
  glyphs.podAxis.bindTooltip('pod line of sight', { sticky: true });
  glyphs.nav.bindTooltip('USV command', { sticky: true });
  const label = { permanent: true, direction: 'right', offset: [6, 0], className: 'auslun-truth-label' };
  glyphs.tgtTruth.bindTooltip('target: simulator truth (unknown to the GCS)', label);
  glyphs.usvTruth.bindTooltip('USV: simulator truth (unknown to the GCS)', label);
  for (const [k, g] of Object.entries(glyphs)) (TRUTH.includes(k) ? layers.truth : layers.live).addLayer(g);
  return glyphs;
}

function show(layer, on, group = layers.live) {
  if (on && !group.hasLayer(layer)) group.addLayer(layer);
  if (!on && group.hasLayer(layer)) group.removeLayer(layer);
}

export function resetLiveMap() {
  layers.live.clearLayers();
  layers.truth.clearLayers();
  resetRunCoverage();
  glyphs = null;
}

function drawPod(g, s) {
  const uav = s.uav && isFinite(s.uav.x_m) ? [s.uav.x_m, s.uav.y_m, s.uav.z_m] : null;
  const on = Boolean(uav && s.pod && isFinite(s.pod.yaw_deg));
  if (on) {
    const pitch = s.pod.pitch_deg;
    const range = pitch > 0.02 ? Math.min(MAX_RANGE_M, uav[2] / Math.tan(deg2rad(pitch))) : MAX_RANGE_M;
    const yaw = s.pod.yaw_deg;
    const half = (s.pod.hfov_deg || 0) / 2;
    const at = (a) => [uav[1] + range * Math.sin(deg2rad(a)), uav[0] + range * Math.cos(deg2rad(a))];
    g.podAxis.setLatLngs([[uav[1], uav[0]], at(yaw)]);
    g.podFov.setLatLngs([[uav[1], uav[0]], at(yaw - half), at(yaw + half)]);
    g.podAxis.setTooltipContent(`pod line of sight: bearing ${bearingText(yaw)}, pitch ${fmt(pitch, 2)}° down, `
      + `HFOV ${fmt(s.pod.hfov_deg, 2)}°${pitch > 0.02 ? `, meets the water at ${fmt(range, 0)} m` : ''}`);
  }
  show(g.podAxis, on); show(g.podFov, on);
}

function drawUsv(g, s) {
  const u = s.usv;
  if (!(u && isFinite(u.x_m))) {
    show(g.usv, false); show(g.usvEll, false); show(g.nav, false); show(g.icpt, false); show(g.icptSigma, false);
    return;
  }
  g.usv.setLatLng([u.y_m, u.x_m]);
  g.usvEll.setLatLngs(ellipsePoints(u));
  const course = courseText(u.vx_m_s, u.vy_m_s);
  g.usv.setTooltipContent(`USV (${fmt(u.x_m)}, ${fmt(u.y_m)}) m, σ ${fmt(u.sigma_xy_m, 2)} m${course ? `, ${course}` : ''}`);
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
    g.nav.setTooltipContent(`USV command: heading ${bearingText(n.heading_deg)} ± ${fmt(n.heading_sigma_deg, 1)}°, `
      + `${fmt(n.distance_m, 0)} m to the aim point`);
    show(g.nav, true);
  } else show(g.nav, false);
  const ip = n && Array.isArray(n.intercept_xy_m) ? n.intercept_xy_m : null;
  const icptOn = Boolean(ip && isFinite(ip[0]) && isFinite(ip[1]));
  if (icptOn) {
    g.icpt.setLatLng([ip[1], ip[0]]);
    g.icpt.setTooltipContent(`intercept (${fmt(ip[0])}, ${fmt(ip[1])}) m in ${fmt(n.time_to_go_s, 0)} s, σ ${fmt(n.intercept_sigma_m, 1)} m`);
    g.icptSigma.setLatLng([ip[1], ip[0]]);
    g.icptSigma.setRadius(Math.max(1, n.intercept_sigma_m || 1));
  }
  show(g.icpt, icptOn); show(g.icptSigma, icptOn);
}

export function drawLive(s) {
  const g = ensureGlyphs();
  drawPod(g, s);
  const t = s.target;
  if (t && isFinite(t.x_m)) {
    g.tgt.setLatLng([t.y_m, t.x_m]);
    g.tgtEll.setLatLngs(ellipsePoints(t));
    const moving = movingText(t.moving_probability);
    const course = courseText(t.vx_m_s, t.vy_m_s);
    g.tgt.setTooltipContent(`target (${fmt(t.x_m)}, ${fmt(t.y_m)}) m, σ ${fmt(t.sigma_xy_m, 2)} m${moving ? `, ${moving}` : ''}${course ? `, ${course}` : ''}${t.predicted ? ' (predicted: out of view)' : ''}`);
    g.tgtEll.setStyle({ dashArray: t.predicted ? '5 4' : null });
    show(g.tgt, true); show(g.tgtEll, true);
  } else { show(g.tgt, false); show(g.tgtEll, false); }
  drawUsv(g, s);
  followUsv(s.usv);
  // simulated runs carry the truth: labelled hollow grey circles, in the truth layer
  const truth = s.truth || {};
  for (const [key, glyph] of [['target_xy_m', g.tgtTruth], ['usv_xy_m', g.usvTruth]]) {
    const p = truth[key];
    const on = Array.isArray(p) && p.length >= 2 && isFinite(p[0]) && isFinite(p[1]);
    if (on) glyph.setLatLng([p[1], p[0]]);
    show(glyph, on, layers.truth);
  }
  if (s.run_id) setTruthAvailable(Boolean(s.truth));
  if (s.run_id) drawRunCoverage(s);
}
