// WristPilot console: access to the server's REST API (/api), either with the admin token
// (Authorization header) or as a signed-in experimenter (the HttpOnly session cookie,
// which the browser sends by itself, plus the session's CSRF token in a header on every
// request that changes state); token storage, JSON requests, and readable errors from
// {"detail": ...} bodies; and the two requests that are not JSON both ways: posting a
// text body (a CSV file) and downloading a file.

import { saveBlob } from './dom.js';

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

// ------------------------------------------------------------ raw requests

let rawUnauthorized = null;

/** Called with the error when a raw request (postText, download) gets a 401 (the console
 *  signs out). */
export function onRawUnauthorized(handler) { rawUnauthorized = handler; }

async function rawFetch(path, init) {
  let res;
  try {
    res = await fetch(path, { cache: 'no-store', credentials: 'same-origin', ...init,
      headers: { ...authHeaders(init.method || 'GET'), ...(init.headers || {}) } });
  } catch {
    throw new ApiError(0, 'Cannot reach the WristPilot server.');
  }
  if (!res.ok) {
    let data = null;
    try { data = JSON.parse(await res.text()); } catch { data = null; }
    const detail = data && typeof data === 'object' ? data.detail : undefined;
    const err = new ApiError(res.status, describeDetail(detail) || `${res.status} ${res.statusText || 'error'}`.trim(), detail);
    err.body = data;
    if (res.status === 401 && rawUnauthorized) rawUnauthorized(err);
    throw err;
  }
  return res;
}

/** POSTs `text` (a CSV file's content) with the console's credentials and returns the
 *  JSON answer; a refused file is an ApiError whose `body` may carry {row, column}. */
export async function postText(path, text, contentType = 'text/csv') {
  const res = await rawFetch(path, { method: 'POST', body: text,
    headers: { 'Content-Type': contentType, Accept: 'application/json' } });
  return res.json();
}

/** Fetches a file with the console's credentials and saves it under the server's file
 *  name (Content-Disposition), else `fallbackName`. */
export async function download(path, fallbackName) {
  const res = await rawFetch(path, { method: 'GET' });
  const disposition = res.headers.get('Content-Disposition') || '';
  const match = /filename="?([^";]+)"?/i.exec(disposition);
  saveBlob(await res.blob(), match ? match[1] : fallbackName);
}
