// What the console takes from the server at start-up (GET /api/config): the supervisor's
// modes in order with their colours, the mission defaults (degrees, as in mission files) and
// the link.  Nothing of it is copied here.
import { api } from './api.js';

export const config = { version: null, link: null, modes: [], confidence_min: null, defaults: null };
const colours = new Map();
const labels = new Map(); // mode -> [plain words, what it does]
const UNKNOWN_COLOUR = '#444';

export async function loadConfig() {
  const c = await api('GET', 'api/config', { what: 'Reading the console configuration' });
  Object.assign(config, c);
  colours.clear();
  labels.clear();
  for (const m of config.modes) {
    colours.set(m.name, m.colour);
    labels.set(m.name, [m.label || m.name, m.description || '']);
  }
  return config;
}

export const isMode = (mode) => colours.has(mode);
export const modeColour = (mode) => colours.get(mode) || UNKNOWN_COLOUR;
// The mode in plain words ("Guiding the USV") and what the system does in it.
export const modeLabel = (mode) => (labels.get(mode) || [mode || '…'])[0];
export const modeDescription = (mode) => (labels.get(mode) || [null, ''])[1];

// The default of a mission-file field (`search`/`pod` section, key), undefined if it has none.
export function fieldDefault(section, key) {
  const sec = config.defaults && config.defaults[section];
  return sec ? sec[key] : undefined;
}

// A new mission: the default hover point and yaw sector; everything else left to the server.
export function defaultMission() {
  const d = config.defaults;
  return {
    name: 'console mission',
    uav: { x: d.uav.x, y: d.uav.y, z: d.uav.z },
    search: { yaw_center_deg: d.search.yaw_center_deg, yaw_span_deg: d.search.yaw_span_deg },
    pod: {},
  };
}
