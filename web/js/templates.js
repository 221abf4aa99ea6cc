// The detector templates of the saved mission (target, USV): shown, uploaded, removed.
import { $ } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { reportError, showMessage } from './messages.js';
import { onRoleChange } from './role.js';

const IDENTITIES = ['target', 'usv'];

function showTemplate(ident, id, t) {
  const img = $(`tpl-${ident}-img`);
  const info = $(`tpl-${ident}-info`);
  const viewer = state.role === 'viewer'; // read-only
  $(`tpl-${ident}-file`).disabled = !id || viewer;
  $(`tpl-${ident}-delete`).disabled = !t || viewer;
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

// Read the templates of the mission in the editor (again only if it changed, unless forced).
export async function refreshTemplates(force) {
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
  for (const ident of IDENTITIES) showTemplate(ident, id, (list || []).find((x) => x.identity === ident));
}

async function upload(ident, ev) {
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
}

async function remove(ident) {
  if (!state.missionId) return;
  try {
    await api('DELETE', `api/missions/${encodeURIComponent(state.missionId)}/templates/${ident}`,
      { auth: true, what: `Removing the ${ident} template` });
    showMessage(`The ${ident} template was removed.`, 'ok');
  } catch (err) {
    reportError(err);
  }
  await refreshTemplates(true);
}

export function initTemplates() {
  for (const ident of IDENTITIES) {
    $(`tpl-${ident}-file`).addEventListener('change', (ev) => upload(ident, ev));
    $(`tpl-${ident}-delete`).addEventListener('click', () => remove(ident));
  }
  onRoleChange(() => refreshTemplates(true));
}
