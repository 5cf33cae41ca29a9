// WristPilot console, study pages: what only they share. The study's hash paths, the
// breadcrumb trail, the instruments' names and the audit trail as a reader sees it. The
// general helpers they use are the console's kit: dom.js (building elements, forms,
// dialogs) and format.js (numbers, times, dates); raw requests are api.js's.

import { h } from './dom.js';
import { DASH, dateTime, secs } from './format.js';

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
