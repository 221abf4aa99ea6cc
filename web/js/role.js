// The role of the token in the field (state.role, from POST api/session): a viewer reads and
// watches; the controls that send commands are disabled and say "viewer: read-only".  The run
// buttons (runs.js), the mission's delete button (runs.js), the template buttons (templates.js)
// and the gimbal button (live_panel.js) are enabled by their own modules, which count the role
// in; this module owns the others (save, the pod pad, resume) and refreshes the former when the
// role changes.  Nothing moves: a disabled control keeps its place.
import { state } from './state.js';

export const READ_ONLY = 'viewer: read-only';
// the controls this module enables or disables
const OWNED = ['#save', '#cam-resume', '.cam-pad button[data-pod]'];
// every command control, for the read-only note in their tooltips
const ALL = [...OWNED, '#start', '#abort', '#recovery-test', '#mission-delete', '#take-pod',
  '#tpl-target-file', '#tpl-target-delete', '#tpl-usv-file', '#tpl-usv-delete'];

export function isViewer() { return state.role === 'viewer'; }

const refreshers = [];
// Called again (with no argument) when the role changes: the owner of some controls sets them.
export function onRoleChange(fn) { refreshers.push(fn); }

export function applyRole() {
  const viewer = isViewer();
  document.body.dataset.role = state.role || 'none';
  for (const sel of OWNED) for (const el of document.querySelectorAll(sel)) el.disabled = viewer;
  for (const sel of ALL) {
    for (const el of document.querySelectorAll(sel)) {
      if (el.dataset.title === undefined) el.dataset.title = el.getAttribute('title') || '';
      const own = el.dataset.title;
      if (viewer) el.setAttribute('title', own ? `${own} (${READ_ONLY})` : READ_ONLY);
      else if (own) el.setAttribute('title', own);
      else el.removeAttribute('title');
    }
  }
  for (const fn of refreshers) fn();
}
