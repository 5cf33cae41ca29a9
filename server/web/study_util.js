// WristPilot console, study pages: shared helpers. Building DOM nodes without innerHTML
// (every string becomes a text node), number and time formatting, the study's hash
// paths, and the two requests api.js does not make: posting a CSV text body and
// downloading a file (both with the console's credentials, as api() sends them).

import { ApiError, authHeaders, describeDetail } from './api.js';

// ------------------------------------------------------------ DOM

/**
 * h('button', {className: 'primary', type: 'button', onclick: fn}, 'Start') -> element.
 * Props: className, dataset (object), hidden/disabled/checked/value and other DOM
 * properties, on<event> listeners, anything else as an attribute. Children: nodes,
 * strings (as text), numbers, null/false (skipped) or arrays of those.
 */
export function h(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(props || {})) {
    if (value == null || value === false && !(key in PROPERTY_KEYS)) continue;
    if (key === 'className') node.setAttribute('class', value);
    else if (key === 'dataset') Object.assign(node.dataset, value);
    else if (key.startsWith('on') && typeof value === 'function') node.addEventListener(key.slice(2), value);
    else if (key in PROPERTY_KEYS) node[key] = value;
    else node.setAttribute(key, value === true ? '' : String(value));
  }
  append(node, children);
  return node;
}

const PROPERTY_KEYS = { hidden: 1, disabled: 1, checked: 1, value: 1, selected: 1, required: 1, multiple: 1 };

export function append(node, children) {
  for (const child of children) {
    if (child == null || child === false) continue;
    if (Array.isArray(child)) append(node, child);
    else node.append(child instanceof Node ? child : String(child));
  }
}

/** Replaces the children of `node` with `children` (same rules as h). */
export function fill(node, ...children) {
  node.replaceChildren();
  append(node, children);
  return node;
}

/** Shows the error's message in `node` (an alert paragraph), or hides it for null. */
export function showError(node, err) {
  if (!node) return;
  const text = err ? (err.message || String(err)) : '';
  node.textContent = text;
  node.hidden = !text;
}

// ------------------------------------------------------------ formatting

const DASH = '—';
const finite = (x) => typeof x === 'number' && Number.isFinite(x);

export function num(x, digits = 1) { return finite(x) ? x.toFixed(digits) : DASH; }
export function secs(x, digits = 1) { return finite(x) ? `${x.toFixed(digits)} s` : DASH; }
export function percent(x, digits = 0) { return finite(x) ? `${(x * 100).toFixed(digits)} %` : DASH; }
export function signed(x, digits = 1) { return finite(x) ? `${x > 0 ? '+' : ''}${x.toFixed(digits)}` : DASH; }

/** A p value as papers print it: "0.012", "< 0.001". */
export function pValue(p) {
  if (!finite(p)) return DASH;
  return p < 0.001 ? '< 0.001' : p.toFixed(3);
}

/** Elapsed milliseconds as m:ss.t (h:mm:ss beyond an hour). */
export function clock(ms) {
  const tenths = Math.max(0, Math.floor(ms / 100));
  const t = tenths % 10;
  const s = Math.floor(tenths / 10) % 60;
  const m = Math.floor(tenths / 600) % 60;
  const hours = Math.floor(tenths / 36000);
  const ss = String(s).padStart(2, '0');
  return hours ? `${hours}:${String(m).padStart(2, '0')}:${ss}` : `${m}:${ss}.${t}`;
}

/** A date and time; timeStyle 'medium' shows the seconds too. */
export function dateTime(iso, timeStyle = 'short') {
  if (!iso) return DASH;
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? DASH : d.toLocaleString([], { dateStyle: 'medium', timeStyle });
}

export function date(iso) {
  if (!iso) return DASH;
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? DASH : d.toLocaleDateString([], { dateStyle: 'medium' });
}

/** "smartwatch" -> "Smartwatch"; interface and course names are lower-case identifiers. */
export function title(name) {
  const s = String(name ?? '');
  return s ? s[0].toUpperCase() + s.slice(1).replace(/[_-]/g, ' ') : s;
}

export const INSTRUMENT_TITLES = { sus: 'SUS', tlx: 'NASA-TLX' };

// ------------------------------------------------------------ hash paths

export const paths = {
  studies: () => '#/study',
  study: (id) => `#/study/${id}`,
  results: (id) => `#/study/${id}/results`,
  runSheet: (id, pid) => `#/study/${id}/p/${pid}`,
  form: (id, pid, instrument, iface) => `#/study/${id}/p/${pid}/${instrument}/${encodeURIComponent(iface)}`,
};

/** The study route of the current hash: {view, studyId, participantId, instrument, iface}. */
export function parseStudyHash(hash = location.hash) {
  const parts = hash.replace(/^#\/?/, '').split('/').filter(Boolean).slice(1);
  const id = (s) => (/^\d+$/.test(s || '') ? Number(s) : null);
  const studyId = id(parts[0]);
  if (studyId == null) return { view: 'studies' };
  if (parts[1] === 'results') return { view: 'results', studyId };
  if (parts[1] === 'p' && id(parts[2]) != null) {
    const participantId = id(parts[2]);
    if ((parts[3] === 'sus' || parts[3] === 'tlx') && parts[4]) {
      return { view: 'form', studyId, participantId, instrument: parts[3], iface: decodeURIComponent(parts[4]) };
    }
    return { view: 'run-sheet', studyId, participantId };
  }
  return { view: 'study', studyId };
}

// ------------------------------------------------------------ raw requests

let unauthorized = null;

/** Called with the error when a raw request gets a 401 (the console signs out). */
export function onRawUnauthorized(handler) { unauthorized = handler; }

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
    if (res.status === 401 && unauthorized) unauthorized(err);
    throw err;
  }
  return res;
}

/** POSTs `text` (a CSV file's content) and returns the JSON answer; a refused file is an
 *  ApiError whose `body` may carry {row, column}. */
export async function postText(path, text, contentType = 'text/csv') {
  const res = await rawFetch(path, { method: 'POST', body: text,
    headers: { 'Content-Type': contentType, Accept: 'application/json' } });
  return res.json();
}

/** Fetches a file with the token and saves it under the server's file name. */
export async function download(path, fallbackName) {
  const res = await rawFetch(path, { method: 'GET' });
  const disposition = res.headers.get('Content-Disposition') || '';
  const match = /filename="?([^";]+)"?/i.exec(disposition);
  saveBlob(await res.blob(), match ? match[1] : fallbackName);
}

/** Offers `blob` as a download called `filename`. */
export function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = h('a', { href: url, download: filename, hidden: true });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

// ------------------------------------------------------------ page parts

/** The breadcrumb trail at the top of every study page: [{label, href}], the last one
 *  being the current page (no link). */
export function crumbs(items) {
  const list = h('ol', { className: 'sx-crumbs' });
  items.forEach((item, i) => {
    const last = i === items.length - 1;
    list.append(h('li', {}, last || !item.href
      ? h('span', { 'aria-current': last ? 'page' : null }, item.label)
      : h('a', { href: item.href }, item.label)));
  });
  return h('nav', { className: 'sx-crumbbar', 'aria-label': 'Study pages' }, list);
}

/** A labelled form field: <label>Text <input ...></label> with an optional hint. */
export function field(labelText, control, hint = null) {
  return h('label', { className: 'sx-field' },
    h('span', { className: 'sx-label' }, labelText), control,
    hint ? h('span', { className: 'sx-hint' }, hint) : null);
}

/** An alert paragraph for errors, hidden until showError fills it. */
export function errorBox(id = null) {
  return h('p', { className: 'sx-error', role: 'alert', id, hidden: true });
}

/** Disables `button` while `fn` runs. */
export async function busy(button, fn) {
  if (button) button.disabled = true;
  try { return await fn(); } finally { if (button && button.isConnected) button.disabled = false; }
}

// ------------------------------------------------------------ dialogs

/**
 * A modal form: formDialog({id, title, intro, fields: [[label, control, hint]], submitLabel,
 * onSubmit}) shows it; onSubmit() runs on submit and may throw (an Error, an ApiError):
 * its message is shown in the dialog, which stays open; else the dialog closes. The
 * dialog is removed from the page when it closes (Cancel, Escape or done).
 */
export function formDialog({ id, title: heading, intro = null, fields, submitLabel, onSubmit }) {
  const error = errorBox(`${id}-error`);
  const submit = h('button', { type: 'submit', className: 'primary', id: `${id}-submit` }, submitLabel);
  const dialog = h('dialog', { className: 'sx-dialog', id, 'aria-labelledby': `${id}-title` });
  const form = h('form', { novalidate: true, onsubmit: async (e) => {
    e.preventDefault();
    showError(error, null);
    await busy(submit, async () => {
      try {
        await onSubmit();
        dialog.close();
      } catch (err) { showError(error, err); }
    });
  } },
  h('h2', { id: `${id}-title` }, heading),
  intro ? h('p', { className: 'sx-hint' }, intro) : null,
  fields.map(([label, control, hint]) => field(label, control, hint)),
  error,
  h('div', { className: 'sx-actions' }, submit,
    h('button', { type: 'button', className: 'quiet', id: `${id}-cancel`, onclick: () => dialog.close() }, 'Cancel')));
  dialog.append(form);
  dialog.addEventListener('close', () => dialog.remove());
  document.body.append(dialog);
  dialog.showModal();
  const first = fields.length ? fields[0][1] : null;
  if (first) first.focus();
  return dialog;
}

// ------------------------------------------------------------ the audit trail

export const ACTION_LABELS = {
  create_study: 'study created', edit_study: 'study edited', timing: 'timing rule',
  add_participant: 'participant added', edit_participant: 'details edited', consent: 'consent',
  hand: 'watch wrist', reorder: 'run order changed', start: 'trial started', finish: 'trial completed',
  abort: 'trial aborted', interrupt: 'trial interrupted', redo: 'redo planned', correct: 'result corrected',
  pins: 'pins', notes: 'notes', import: 'imported',
};

const VALUE_KEYS = { travel_time_s: 'travel', total_time_s: 'total', penalty_s: 'penalty',
  course_time_s: 'course clock', manual_time_s: 'Start → Stop', consent_at: 'consent',
  age_band: 'age band', prior_experience: 'experience', redo_of: 'redo of trial', redone_state: 'which was' };
// Keys an entry carries for the record that say nothing new to a reader of the history.
const QUIET_KEYS = new Set(['id', 'started_at', 'ended_at', 'answers']);

function auditValue(key, value) {
  if (value == null || value === '') return DASH;
  if (key.endsWith('_at')) return dateTime(value);
  if (key.endsWith('_s') && typeof value === 'number') return secs(value, 2);
  if (key === 'order' && Array.isArray(value)) return value.join(' ');
  if (Array.isArray(value)) return value.join(', ');
  if (typeof value === 'object') return JSON.stringify(value);
  return String(value);
}

/** What an audit entry changed, readable: "pins 1 → 2 · travel 28.31 s → 31.50 s". The
 *  reason, when there is one, is left out (auditReason). */
export function auditChange(entry) {
  const before = entry.before || {};
  const after = entry.after || {};
  const keys = [...new Set([...Object.keys(before), ...Object.keys(after)])]
    .filter((key) => key !== 'reason' && !QUIET_KEYS.has(key));
  return keys.map((key) => {
    const label = VALUE_KEYS[key] || key.replace(/_/g, ' ');
    if (!(key in before)) return `${label} ${auditValue(key, after[key])}`;
    if (!(key in after)) return `${label} was ${auditValue(key, before[key])}`;
    return `${label} ${auditValue(key, before[key])} → ${auditValue(key, after[key])}`;
  }).join(' · ');
}

export function auditReason(entry) {
  return (entry.after && entry.after.reason) || '';
}

/** The entries (newest first) as a list: time, account, action and target, what changed,
 *  and the reason. `prefix` ("participant P01 ") is left off the targets. */
export function auditList(entries, prefix = '') {
  if (!entries.length) return h('p', { className: 'empty' }, 'No changes recorded yet.');
  return h('ol', { className: 'sx-history' }, entries.map((e) => {
    const target = prefix && e.target.startsWith(prefix) ? e.target.slice(prefix.length) : e.target;
    const change = auditChange(e);
    const reason = auditReason(e);
    return h('li', { className: 'sx-history-entry', dataset: { action: e.action, entryId: String(e.id) } },
      h('div', { className: 'sx-history-head' },
        h('time', { dateTime: e.at, className: 'sx-history-time' }, dateTime(e.at, 'medium')),
        h('span', { className: 'sx-history-account' }, e.account),
        h('b', { className: 'sx-history-action' }, ACTION_LABELS[e.action] || e.action.replace(/_/g, ' ')),
        target ? h('span', { className: 'sx-history-target' }, target) : null),
      change ? h('div', { className: 'sx-history-change' }, change) : null,
      reason ? h('div', { className: 'sx-history-reason' }, `reason: ${reason}`) : null);
  }));
}
