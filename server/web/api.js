// WristPilot console: access to the server's REST API (/api), either with the admin token
// (Authorization header) or as a signed-in experimenter (the HttpOnly session cookie,
// which the browser sends by itself, plus the session's CSRF token in a header on every
// request that changes state); token storage, JSON requests, and readable errors from
// {"detail": ...} bodies.

const TOKEN_KEY = 'wristpilot.admin';

export function getToken() {
  try { return localStorage.getItem(TOKEN_KEY) || ''; } catch { return ''; }
}

export function setToken(token) {
  try { localStorage.setItem(TOKEN_KEY, token); } catch { /* private mode: memory only */ }
}

export function clearToken() {
  try { localStorage.removeItem(TOKEN_KEY); } catch { /* ignore */ }
}

// The CSRF token of the signed-in session; kept in memory only (GET /api/auth/me gives it
// back after a reload).
let csrfToken = '';

export function setCsrfToken(token) {
  csrfToken = token || '';
}

/** Headers that authenticate a request made outside api() (e.g. a download). */
export function authHeaders(method = 'GET') {
  const headers = {};
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  else if (csrfToken && method !== 'GET' && method !== 'HEAD') headers['X-CSRF-Token'] = csrfToken;
  return headers;
}

/** An HTTP or network failure; `status` is 0 when the server could not be reached. */
export class ApiError extends Error {
  constructor(status, message, detail = null) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.detail = detail;
  }
}

/** Turns a FastAPI `detail` (a string, or a list of {loc, msg}) into one readable line. */
export function describeDetail(detail) {
  if (detail == null) return '';
  if (typeof detail === 'string') return detail;
  if (Array.isArray(detail)) {
    return detail.map((item) => {
      if (item && typeof item === 'object') {
        const loc = Array.isArray(item.loc) ? item.loc.filter((p) => p !== 'body').join('.') : '';
        const msg = item.msg ?? item.message ?? JSON.stringify(item);
        return loc ? `${loc}: ${msg}` : msg;
      }
      return String(item);
    }).join('; ');
  }
  if (typeof detail === 'object') return detail.msg ?? detail.message ?? JSON.stringify(detail);
  return String(detail);
}

let unauthorizedHandler = null;

/** Called once with the ApiError whenever a request made with the stored token gets a 401. */
export function onUnauthorized(handler) {
  unauthorizedHandler = handler;
}

/**
 * JSON request to the server. Resolves to the parsed body (or null when empty);
 * rejects with ApiError. `token` defaults to the stored admin token; `keepalive`: the
 * request completes even if the page is left or reloaded meanwhile.
 */
export async function api(path, { method = 'GET', body, token = getToken(), signal,
                                  keepalive = false } = {}) {
  const headers = { Accept: 'application/json' };
  if (token) headers.Authorization = `Bearer ${token}`;
  else if (csrfToken && method !== 'GET' && method !== 'HEAD') headers['X-CSRF-Token'] = csrfToken;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  let res;
  try {
    res = await fetch(path, {
      method, headers, signal, keepalive, cache: 'no-store',
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (err) {
    if (err && err.name === 'AbortError') throw err;
    throw new ApiError(0, 'Cannot reach the WristPilot server.');
  }
  const text = await res.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = null; }
  }
  if (!res.ok) {
    const detail = data && typeof data === 'object' ? data.detail : undefined;
    const message = describeDetail(detail) || `${res.status} ${res.statusText || 'error'}`.trim();
    const err = new ApiError(res.status, message, detail);
    const stale = token ? token === getToken() : Boolean(csrfToken);
    if (res.status === 401 && stale && unauthorizedHandler) unauthorizedHandler(err);
    throw err;
  }
  return data;
}

/** REST path of a rig, e.g. rigPath('sim', '/mode') -> /api/rigs/sim/mode */
export function rigPath(rig, suffix = '') {
  return `/api/rigs/${encodeURIComponent(rig)}${suffix}`;
}

/** ws:// or wss:// URL on this page's host for a server path. */
export function socketUrl(path) {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${proto}//${location.host}${path}`;
}
