// A base image under the map, from a file the operator picks: PNG or JPEG, placed in the
// mission's local frame by its corners in local metres (x east, y north; north up, no
// rotation) or by a world file (.pgw / .jgw / .wld: pixel size, no rotation terms, the centre
// of the upper-left pixel).  The file is read in the browser (an object URL): it never leaves
// it, and nothing comes from the internet.  Shown in its own pane under the grid and the
// polygon, with an opacity slider.
import { showMessage } from './messages.js';
import { map } from './map.js';
import { control, panelToggle } from './map_panel.js';

export const BASE_PANE = 'basePane';
const IMAGE_TYPES = ['image/png', 'image/jpeg'];
const base = { overlay: null, url: null, size: null, name: '' };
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
  el.status.textContent = `${base.name} (${base.size[0]}×${base.size[1]} px) at x ${c[0]}…${c[2]} m, y ${c[1]}…${c[3]} m`;
}

function removeBase() {
  if (base.overlay) map.removeLayer(base.overlay);
  if (base.url) URL.revokeObjectURL(base.url);
  base.overlay = null;
  base.url = null;
  base.size = null;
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

async function loadImage() {
  const file = el.file.files && el.file.files[0];
  if (!file) return;
  if (!IMAGE_TYPES.includes(file.type) && !/\.(png|jpe?g)$/i.test(file.name)) {
    showMessage(`Base image not loaded: ${file.name} is not a PNG or JPEG file.`, 'error');
    return;
  }
  const url = URL.createObjectURL(file);
  try {
    base.size = await imageSize(url);
  } catch (err) {
    URL.revokeObjectURL(url);
    showMessage(`Base image not loaded: ${err.message}.`, 'error');
    return;
  }
  if (base.overlay) { map.removeLayer(base.overlay); base.overlay = null; }
  if (base.url) URL.revokeObjectURL(base.url);
  base.url = url;
  base.name = file.name;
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
    <label class="auslun-wide">image (PNG, JPEG) <input id="base-file" type="file" accept="image/png,image/jpeg,.png,.jpg,.jpeg"></label>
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
    <div class="auslun-note">corners in local metres, north up; the file stays in this browser</div>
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
