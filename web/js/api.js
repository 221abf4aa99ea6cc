// The one fetch wrapper of the console (the token on control requests) and the readable error it
// throws: every HTTP failure names the field and the reason where it can.  The session
// (POST api/session): the token traded for an HttpOnly cookie that the page's fetches, its
// WebSockets and the 3D scene's iframe carry, since browsers put no header on those; off loopback
// every read needs it.  The cookie reads and watches only: commands send the token as
// `Authorization: Bearer`.
import { $ } from './util.js';

const TOKEN_KEY = 'auslun.token';

export class ApiError extends Error {
  constructor(status, message, fields) {
    super(message);
    this.status = status;
    this.fields = fields || [];
  }
}

export function getToken() { return ($('token').value || '').trim(); }

// The token field: kept in localStorage, shown or hidden on request.
export function initToken() {
  const tokenEl = $('token');
  try { tokenEl.value = localStorage.getItem(TOKEN_KEY) || ''; } catch (_) { /* storage disabled */ }
  tokenEl.addEventListener('input', () => {
    try { localStorage.setItem(TOKEN_KEY, tokenEl.value.trim()); } catch (_) { /* storage disabled */ }
  });
  $('token-show').addEventListener('click', () => {
    tokenEl.type = tokenEl.type === 'password' ? 'text' : 'password';
    $('token-show').textContent = tokenEl.type === 'password' ? 'show' : 'hide';
  });
}

function detailText(detail, fields) {
  if (Array.isArray(detail)) {
    return detail.map((d) => {
      if (d && typeof d === 'object') {
        let field = d.field;
        if (!field && Array.isArray(d.loc)) {
          field = d.loc.filter((p, i) => !(i === 0 && (p === 'body' || p === 'query' || p === 'path'))).join('.');
        }
        field = field || '(request)';
        const reason = d.reason || d.msg || JSON.stringify(d);
        fields.push(field);
        return `${field}: ${reason}`;
      }
      return String(d);
    }).join('; ');
  }
  if (detail && typeof detail === 'object') return JSON.stringify(detail);
  return (detail === undefined || detail === null || detail === '') ? '' : String(detail);
}

function statusHead(status) {
  switch (status) {
    case 401:
      return getToken() ? 'unauthorized (401): the server rejected the token; check the token field'
        : 'unauthorized (401): enter the operator token (printed by `auslun serve`, stored in DATA_DIR/token)';
    case 403: return 'forbidden (403): viewer: read-only';
    case 404: return 'not found (404)';
    case 409: return 'refused (409)';
    case 413: return 'too large (413)';
    case 422: return 'invalid input (422)';
    default: return status >= 500 ? `server error (HTTP ${status})` : `HTTP ${status}`;
  }
}

// Turn an error response into a sentence that names the field and the reason.
function describeHttpError(status, body, what) {
  const detail = body && typeof body === 'object' && 'detail' in body ? body.detail : body;
  const fields = [];
  const text = detailText(detail, fields);
  return new ApiError(status, `${what} failed: ${statusHead(status)}${text ? ': ' + text : ''}`, fields);
}

// Throws ApiError with a readable message; returns the parsed JSON (or the text), or with
// `raw` the Response itself when it succeeded (a binary answer: an image and its headers).
export async function api(method, path, { body, auth = false, form, what, raw: rawResponse = false } = {}) {
  const label = what || `${method} /${path}`;
  const headers = { Accept: 'application/json' };
  if (auth && getToken()) headers.Authorization = `Bearer ${getToken()}`;
  let payload;
  if (form) {
    payload = form;
  } else if (body !== undefined) {
    headers['Content-Type'] = 'application/json';
    payload = JSON.stringify(body);
  }
  let resp;
  try {
    resp = await fetch(path, { method, headers, body: payload, cache: 'no-store' });
  } catch (err) {
    throw new ApiError(0, `${label} failed: cannot reach the server (${err.message || err})`);
  }
  if (rawResponse && resp.ok) return resp;
  const ctype = resp.headers.get('content-type') || '';
  let data = null;
  const raw = await resp.text();
  if (ctype.includes('json') && raw) {
    try { data = JSON.parse(raw); } catch (_) { data = raw; }
  } else {
    data = raw;
  }
  if (!resp.ok) throw describeHttpError(resp.status, data, label);
  return data;
}

// Trade `token` for the session cookie: the answer ({role, reads_need_token, expires_in_s}), or
// null when the server refuses the token (401).  Throws ApiError when the server cannot be reached.
export async function openSession(token) {
  let resp;
  try {
    resp = await fetch('api/session', { method: 'POST', cache: 'no-store',
      headers: { Authorization: `Bearer ${token}`, Accept: 'application/json' } });
  } catch (err) {
    throw new ApiError(0, `the session failed: cannot reach the server (${err.message || err})`);
  }
  if (resp.status === 401) return null;
  if (!resp.ok) throw new ApiError(resp.status, `the session failed: ${statusHead(resp.status)}`);
  return resp.json();
}

// Clear the session cookie (the token field was emptied).
export async function closeSession() {
  try { await fetch('api/session', { method: 'DELETE', cache: 'no-store' }); } catch (_) { /* the server is down */ }
}
