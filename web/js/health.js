// The server pill of the top bar (GET /api/health): status, version, link and, on a MAVLink
// link, whether the vehicle is ready.
import { setPill } from './util.js';
import { api } from './api.js';

export async function checkHealth() {
  try {
    const h = await api('GET', 'api/health', { what: 'Health check' });
    const v = h.vehicle;
    const link = h.link === 'mavlink' && v
      ? ` · MAVLink ${v.device}: ${v.ready ? 'vehicle ready' : 'waiting (' + v.missing.join('; ') + ')'}`
      : (h.link ? ` · link ${h.link}` : '');
    setPill('server-status', `server ${h.status}${h.version ? ' · v' + h.version : ''}${link}`,
      h.status === 'ok' && (!v || v.ready));
    return true;
  } catch (err) {
    setPill('server-status', 'server: unreachable', false);
    return false;
  }
}
