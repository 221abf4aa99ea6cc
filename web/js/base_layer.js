// A base image under the map, from a file the operator picks.  PNG or JPEG: read in the browser
// (an object URL: the file never leaves it) and placed in the mission's local frame by its
// corners in local metres (x east, y north; north up, no rotation) or by a world file (.pgw /
// .jgw / .wld: pixel size, no rotation terms, the centre of the upper-left pixel).  GeoTIFF or
// MBTiles: browsers decode neither, so the file goes to `POST /api/base-layer` with the
// mission's geographic origin (the Import fields, as for a GeoJSON / KML import) and the saved
// mission's id; the server answers one PNG warped into the local frame and its corners
// (X-Bounds-M), placed as a PNG's, and keeps nothing.  Nothing comes from the internet.  Shown in
// its own pane under the grid and the polygon, with an opacity slider.
import { $ } from './util.js';
import { api } from './api.js';
import { showMessage } from './messages.js';
import { map } from './map.js';
import { control, panelToggle } from './map_panel.js';
import { state } from './state.js';

export const BASE_PANE = 'basePane';
const IMAGE_TYPES = ['image/png', 'image/jpeg'];
const SERVER_FILE = /\.(tiff?|mbtiles)$/i;
const base = { overlay: null, url: null, size: null, name: '', info: '' };
const el = {};

// Corners [west, south, east, north] (m) from a world file's six lines and the image size (px).
export function worldFileBounds(text, width, height) {
  const v = String(text).trim().split(/\s+/).map(Number);
  if (v.length < 6 || v.slice(0, 6).some((x) => !isFinite(x))) throw new Error('a world file has six numbers, one a line');
  const [a, d, b, e, c, f] = v;
  if (Math.abs(b) > 1e-12 || Math.abs(d) > 1e-12) throw new Error('rotated world files are not supported (lines 2 and 3 must be 0)');
  if (!(a > 0) || !(e < 0)) throw new Error('expected a positive x pixel size (line 1) and a negative y pixel size (line 4)');
  const west = c - a / 2;
  const north = f - e / 2;
  return [west, north + e * height, west + a * width, north];
}

function corners() {
  const v = ['west', 'south', 'east', 'north'].map((k) => el[k].value.trim());
  if (v.some((s) => s === '')) return null;
  const n = v.map(Number);
  if (n.some((x) => !isFinite(x))) return null;
  return n;
}

function setCorners(c) {
  ['west', 'south', 'east', 'north'].forEach((k, i) => { el[k].value = String(Math.round(c[i] * 100) / 100); });
}

function apply() {
  if (!base.url) return;
  const c = corners();
  if (!c || !(c[2] > c[0]) || !(c[3] > c[1])) {
    el.status.textContent = 'give the corners: west < east, south < north (local metres)';
    return;
  }
  const bounds = L.latLngBounds([c[1], c[0]], [c[3], c[2]]);
  const opacity = Number(el.opacity.value);
  if (base.overlay) {
    base.overlay.setBounds(bounds);
    base.overlay.setOpacity(opacity);
  } else {
    base.overlay = L.imageOverlay(base.url, bounds, {
      pane: BASE_PANE, opacity, interactive: false, className: 'auslun-base-image', alt: base.name,
    }).addTo(map);
  }
  el.status.textContent = `${base.name} (${base.size[0]}×${base.size[1]} px) at x ${c[0]}…${c[2]} m, y ${c[1]}…${c[3]} m`
    + (base.info ? ` · ${base.info}` : '');
}

function removeBase() {
  if (base.overlay) map.removeLayer(base.overlay);
  if (base.url) URL.revokeObjectURL(base.url);
  base.overlay = null;
  base.url = null;
  base.size = null;
  base.info = '';
  el.file.value = '';
  el.world.value = '';
  el.status.textContent = 'no base image';
}

function imageSize(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve([img.naturalWidth, img.naturalHeight]);
    img.onerror = () => reject(new Error('the file is not a readable PNG or JPEG image'));
    img.src = url;
  });
}

// Shows the image at `url` (revoked if it does not load) in place of the current one.
async function showImage(url, name, info) {
  let size;
  try {
    size = await imageSize(url);
  } catch (err) {
    URL.revokeObjectURL(url);
    throw err;
  }
  if (base.overlay) { map.removeLayer(base.overlay); base.overlay = null; }
  if (base.url) URL.revokeObjectURL(base.url);
  Object.assign(base, { url, size, name, info });
}

function refuse(text) {
  el.file.classList.add('invalid');
  el.status.textContent = text;
  showMessage(`Base image not loaded: ${text}.`, 'error');
}

// A GeoTIFF or MBTiles file: warped and placed by the server (the origin of the Import fields).
async function loadViaServer(file) {
  const lat = $('origin-lat').value.trim();
  const lon = $('origin-lon').value.trim();
  if (lat === '' || lon === '') {
    refuse(`${file.name} is placed by its geographic coordinates: give the mission's origin first (origin lat and lon, under Import)`);
    return;
  }
  const params = new URLSearchParams({ origin_lat: lat, origin_lon: lon });
  const alt = $('origin-alt').value.trim();
  if (alt !== '') params.set('origin_alt', alt);
  if (state.missionId) params.set('mission_id', state.missionId);
  const form = new FormData();
  form.append('file', file, file.name);
  el.status.textContent = `reading ${file.name} on the server…`;
  let resp;
  try {
    resp = await api('POST', `api/base-layer?${params}`, { form, auth: true, raw: true, what: `Loading the base image ${file.name}` });
  } catch (err) {
    el.file.classList.add('invalid');
    el.status.textContent = `not loaded: ${err.message}`;
    showMessage(err.message, 'error');
    return;
  }
  const bounds = (resp.headers.get('X-Bounds-M') || '').split(',').map(Number);
  if (bounds.length !== 4 || bounds.some((v) => !isFinite(v))) {
    refuse(`the server gave no corners for ${file.name}`);
    return;
  }
  const info = resp.headers.get('X-Base-Layer') || '';
  try {
    await showImage(URL.createObjectURL(await resp.blob()), file.name, info);
  } catch (err) {
    refuse(err.message);
    return;
  }
  el.world.value = '';
  setCorners(bounds);
  apply();
  showMessage(`Base image ${file.name} placed by the server (${info}); the file was not kept.`, 'ok');
}

async function loadImage() {
  const file = el.file.files && el.file.files[0];
  if (!file) return;
  el.file.classList.remove('invalid');
  if (SERVER_FILE.test(file.name) || file.type === 'image/tiff') {
    await loadViaServer(file);
    return;
  }
  if (!IMAGE_TYPES.includes(file.type) && !/\.(png|jpe?g)$/i.test(file.name)) {
    refuse(`${file.name} is not a PNG, JPEG, GeoTIFF or MBTiles file`);
    return;
  }
  try {
    await showImage(URL.createObjectURL(file), file.name, '');
  } catch (err) {
    refuse(err.message);
    return;
  }
  if (!corners()) { // a first guess: the view, at the image's aspect ratio; the operator corrects it
    const b = map.getBounds();
    const w = (b.getEast() - b.getWest()) * 0.8;
    const h = w * base.size[1] / base.size[0];
    const cx = (b.getEast() + b.getWest()) / 2;
    const cy = (b.getNorth() + b.getSouth()) / 2;
    setCorners([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]);
  }
  await loadWorldFile();
  apply();
  showMessage(`Base image ${file.name} shown under the map (read in the browser, not uploaded).`, 'ok');
}

async function loadWorldFile() {
  const file = el.world.files && el.world.files[0];
  if (!file || !base.size) return;
  try {
    setCorners(worldFileBounds(await file.text(), base.size[0], base.size[1]));
  } catch (err) {
    showMessage(`World file ${file.name} not used: ${err.message}.`, 'error');
  }
}

const FORM = `<button id="base-toggle" type="button" class="auslun-btn">base image</button>
  <div id="base-panel" class="auslun-ctl auslun-panel auslun-panel-down auslun-form" hidden>
    <label class="auslun-wide">image (PNG, JPEG, GeoTIFF, MBTiles) <input id="base-file" type="file" accept="image/png,image/jpeg,image/tiff,.png,.jpg,.jpeg,.tif,.tiff,.mbtiles"></label>
    <label class="auslun-wide">world file (optional) <input id="base-world" type="file" accept=".pgw,.jgw,.wld,.pngw,.jpgw,.jpegw,text/plain"></label>
    <div class="auslun-grid">
      <label>west x <input id="base-west" type="number" step="any"></label>
      <label>east x <input id="base-east" type="number" step="any"></label>
      <label>south y <input id="base-south" type="number" step="any"></label>
      <label>north y <input id="base-north" type="number" step="any"></label>
    </div>
    <label class="auslun-wide">opacity <input id="base-opacity" type="range" min="0" max="1" step="0.05" value="0.7"></label>
    <div class="auslun-row"><button id="base-remove" type="button">remove</button></div>
    <div id="base-status" class="auslun-note">no base image</div>
    <div class="auslun-note">PNG, JPEG: corners in local metres, north up; the file stays in this browser</div>
    <div class="auslun-note">GeoTIFF, MBTiles: placed by the server from the origin under Import; not kept</div>
  </div>`;

export function baseLayerControl() {
  if (!map.getPane(BASE_PANE)) map.createPane(BASE_PANE).style.zIndex = 150;
  return control('topright', (div) => {
    div.id = 'base-layer';
    div.innerHTML = FORM;
    for (const k of ['file', 'world', 'west', 'east', 'south', 'north', 'opacity', 'remove', 'status']) {
      el[k] = div.querySelector(`#base-${k}`);
    }
    el.file.addEventListener('change', loadImage);
    el.world.addEventListener('change', async () => { await loadWorldFile(); apply(); });
    for (const k of ['west', 'east', 'south', 'north']) el[k].addEventListener('change', apply);
    el.opacity.addEventListener('input', () => { if (base.overlay) base.overlay.setOpacity(Number(el.opacity.value)); });
    el.remove.addEventListener('click', removeBase);
    panelToggle(div.querySelector('#base-toggle'), div.querySelector('#base-panel'));
  }, 'auslun-base');
}
