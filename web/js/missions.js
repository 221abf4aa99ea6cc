// The saved missions: list, save (POST, then PUT for the same mission), load, new, delete,
// export as a mission file, and import (a mission file into the editor; GeoJSON / KML through
// the server with the geographic origin of the form).
import { $ } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { clearFieldMarks, markFields, reportError, showMessage } from './messages.js';
import { defaultMission } from './config.js';
import { buildMission, loadMissionIntoEditor, updateMissionLabel } from './mission_form.js';

export async function refreshMissions() {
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

// Save the editor's mission; false (with the reason shown) if it was not saved.
export async function saveMission() {
  const { mission, errors } = buildMission();
  if (errors.length) {
    markFields(errors.map((e) => e.field));
    showMessage(`Not saved: ${errors.map((e) => `${e.field}: ${e.reason}`).join('; ')}`, 'error');
    return false;
  }
  const updating = Boolean(state.missionId);
  try {
    const rec = updating
      ? await api('PUT', `api/missions/${encodeURIComponent(state.missionId)}`, { body: mission, auth: true, what: 'Saving the mission' })
      : await api('POST', 'api/missions', { body: mission, auth: true, what: 'Saving the mission' });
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

async function loadSelected() {
  const id = $('missions').value;
  if (!id) { showMessage('Choose a saved mission in the list first.', 'warn'); return; }
  try {
    const rec = await api('GET', `api/missions/${encodeURIComponent(id)}`, { what: 'Loading the mission' });
    loadMissionIntoEditor(rec.mission, { id: rec.id });
    showMessage(`Mission "${rec.name}" loaded (id ${rec.id}).`, 'ok');
  } catch (err) { reportError(err); }
}

async function deleteMission() {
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
}

function exportMission() {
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
}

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

async function importJson(file) {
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
}

async function importFile(ev) {
  const file = ev.target.files && ev.target.files[0];
  if (!file) return;
  try {
    const ext = (file.name.split('.').pop() || '').toLowerCase();
    if (ext === 'json') {
      await importJson(file);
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
}

export function initMissions() {
  $('save').addEventListener('click', saveMission);
  $('mission-load').addEventListener('click', () => {
    if (state.dirty && !window.confirm('Load another mission and discard the unsaved changes of this one?')) return;
    loadSelected();
  });
  $('mission-new').addEventListener('click', () => {
    if (state.dirty && !window.confirm('Start a new mission and discard the unsaved changes of this one?')) return;
    loadMissionIntoEditor(defaultMission(), { fit: false });
    showMessage('New mission: draw its polygon.', 'info');
  });
  $('mission-delete').addEventListener('click', deleteMission);
  $('export').addEventListener('click', exportMission);
  $('import-file').addEventListener('change', importFile);
}
