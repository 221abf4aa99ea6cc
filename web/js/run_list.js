// The runs the server has (GET /api/runs): a table of each run's mission, seed, result, time to
// the handoff, target error and recoveries; a click follows that run.  The summary line says the
// same of the followed run once it has ended.
import { $, esc, fmt } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { reportError } from './messages.js';

let onSelect = () => {};

const RESULT_WORDS = { handoff: 'handed off', timeout: 'timed out', aborted: 'aborted' };

function resultText(r) {
  if (r.status === 'running') return 'running';
  if (r.status === 'interrupted') return 'interrupted';
  return RESULT_WORDS[r.outcome] || r.outcome || r.status;
}

const recText = (r) => (typeof r.recoveries === 'number' ? `${r.recoveries_succeeded ?? 0} / ${r.recoveries}` : '–');

// Refresh the table; the list (oldest first), or null if the server could not be asked.
export async function refreshRuns() {
  let runs;
  try {
    runs = await api('GET', 'api/runs', { what: 'Listing the runs' });
  } catch (err) { reportError(err, undefined, 'server'); return null; }
  state.runs = Array.isArray(runs) ? runs : [];
  render();
  return state.runs;
}

function render() {
  const body = $('runs').querySelector('tbody');
  body.innerHTML = '';
  for (const r of [...state.runs].reverse()) {
    const tr = document.createElement('tr');
    tr.dataset.run = r.id;
    tr.tabIndex = 0;
    tr.className = `${r.id === state.followId ? 'followed ' : ''}status-${r.status}`;
    tr.title = `follow run ${r.id}`;
    tr.innerHTML = `<td>${esc(r.id)}</td><td>${esc(r.mission_name || r.mission_id)}</td><td>${esc(r.seed ?? '–')}</td>`
      + `<td>${esc(resultText(r))}</td><td>${esc(fmt(r.time_to_handoff_s, 0, ' s'))}</td>`
      + `<td>${esc(fmt(r.target_error_m, 1, ' m'))}</td><td>${esc(recText(r))}</td>`;
    const pick = () => { onSelect(r.id); render(); };
    tr.addEventListener('click', pick);
    tr.addEventListener('keydown', (ev) => { if (ev.key === 'Enter' || ev.key === ' ') { ev.preventDefault(); pick(); } });
    body.append(tr);
  }
}

// The followed run's summary (its record from GET /api/runs/{id}), once it has ended.
export function showRunSummary(run) {
  const s = run.summary || {};
  const rec = Array.isArray(s.recoveries) ? s.recoveries : [];
  const ok = rec.filter((x) => x && x.success).length;
  const parts = [`Run ${run.id}: ${resultText(run)}`];
  if (typeof run.seed === 'number') parts.push(`seed ${run.seed}`);
  if (typeof s.time_to_handoff_s === 'number') parts.push(`handoff after ${fmt(s.time_to_handoff_s, 0)} s`);
  if (typeof s.target_error_m === 'number') parts.push(`target off by ${fmt(s.target_error_m, 1)} m at the handoff`);
  if (rec.length) parts.push(`USV recoveries ${ok} of ${rec.length}`);
  if (Array.isArray(s.revisits) && s.revisits.length) parts.push(`target re-checked ${s.revisits.length} times`);
  if (run.status === 'interrupted' && s.reason) parts.push(`(${s.reason})`);
  $('run-summary').textContent = parts.join(' · ');
  render();
}

export function initRunList(select) {
  onSelect = select;
}
