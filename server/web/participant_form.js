// WristPilot: the participant's page (/form/): one SUS or NASA-TLX form, opened by the
// code the experimenter made on the run sheet (in the link's #fragment, or typed in).
// The code goes in the X-Form-Code header of the page's only two requests, GET and POST
// /api/form; no cookie or console token is ever sent (credentials: 'omit'), and nothing
// on the page leads anywhere else. The form is the console's own (questionnaire_forms.js),
// with the participant's NASA-TLX pair order; a half-filled form is kept in this
// tablet's localStorage until it is submitted.

import { SusForm, TlxForm, draftKey, loadDraft, saveDraft, clearDraft, installFormStyle } from './questionnaire_forms.js';
import { h, fill, showError, busy, errorBox, q } from './dom.js';
import { title } from './format.js';
import { INSTRUMENT_TITLES } from './study_util.js';

const root = q('#pf');

function codeFromHash() {
  return decodeURIComponent(location.hash.replace(/^#/, '')).trim();
}

/** A request with the code and nothing else; rejects with {status, message}. */
async function formRequest(code, method = 'GET', body = undefined) {
  let res;
  try {
    res = await fetch('/api/form', {
      method, credentials: 'omit', cache: 'no-store', referrerPolicy: 'no-referrer',
      headers: { Accept: 'application/json', 'X-Form-Code': code,
        ...(body === undefined ? {} : { 'Content-Type': 'application/json' }) },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch {
    throw Object.assign(new Error('Cannot reach the server; check the tablet’s network and try again.'), { status: 0 });
  }
  let data = null;
  try { data = await res.json(); } catch { data = null; }
  if (!res.ok) {
    const detail = data && typeof data.detail === 'string' ? data.detail : `${res.status} error`;
    throw Object.assign(new Error(detail), { status: res.status });
  }
  return data;
}

function askForCode(message = null) {
  const input = h('input', { id: 'pf-code', type: 'text', autocomplete: 'off', autocapitalize: 'characters',
    spellcheck: 'false', maxlength: 20, placeholder: 'XXXX-XXXX-XXXX', inputmode: 'text' });
  const error = errorBox('pf-error');
  const button = h('button', { type: 'submit', className: 'primary', id: 'pf-open' }, 'Open the questionnaire');
  fill(root,
    h('h1', {}, 'Questionnaire'),
    h('form', { className: 'card sq-form', id: 'pf-code-form', novalidate: true, onsubmit: (e) => {
      e.preventDefault();
      const code = input.value.trim();
      if (!code) { showError(error, new Error('Enter the code the experimenter gave you.')); return; }
      history.replaceState(null, '', `#${encodeURIComponent(code)}`);
      open(code);
    } },
    h('label', { className: 'sx-field' }, h('span', { className: 'sx-label' }, 'Code from the experimenter'), input),
    h('div', { className: 'sx-actions' }, button), error));
  if (message) showError(error, new Error(message));
  input.focus();
}

async function open(code) {
  fill(root, h('p', { className: 'fine' }, 'loading…'));
  let link;
  try {
    link = await formRequest(code);
  } catch (err) {
    history.replaceState(null, '', location.pathname);
    askForCode(err.message);
    return;
  }
  showForm(code, link);
}

function showForm(code, link) {
  const { instrument } = link;
  const name = `${INSTRUMENT_TITLES[instrument]} · ${title(link.interface)}`;
  const key = draftKey(link.participant_id, link.interface, instrument);
  const form = instrument === 'sus' ? new SusForm(link.form) : new TlxForm(link.form);
  form.onchange = () => saveDraft(key, form.snapshot());
  const rendered = form.render();
  const draft = loadDraft(key);
  if (draft) form.restore(draft);
  const error = errorBox('sq-error');
  const submit = h('button', { type: 'submit', className: 'primary sq-submit', id: 'sq-submit' }, 'Submit');
  fill(root,
    h('div', { className: 'sx-head' }, h('div', { className: 'sx-title' },
      h('h1', {}, name),
      h('p', { className: 'sx-meta' }, `Participant ${link.participant} · answer about the ${title(link.interface)} you just used`))),
    h('form', { className: `card sq-form sq-${instrument}`, id: `sq-${instrument}`, novalidate: true, onsubmit: async (e) => {
      e.preventDefault();
      const missing = form.missing();
      if (missing) {
        showError(error, new Error(missing.message));
        form.mark(missing);
        return;
      }
      form.mark(null);
      showError(error, null);
      await busy(submit, async () => {
        try {
          await formRequest(code, 'POST', { answers: form.answers() });
        } catch (err) {
          showError(error, new Error(`Not submitted: ${err.message}`));
          return;
        }
        clearDraft(key);
        history.replaceState(null, '', location.pathname);
        fill(root, h('div', { className: 'card sq-form', id: 'pf-done', role: 'status' },
          h('h1', {}, 'Thank you'),
          h('p', {}, 'Your answers are saved. Please hand the tablet back to the experimenter.')));
      });
    } },
    rendered,
    h('div', { className: 'sq-footer' }, error, h('div', { className: 'sx-actions' }, submit))));
}

installFormStyle();
// A new link opened in the same tab changes only the fragment: no page load.
window.addEventListener('hashchange', () => {
  const code = codeFromHash();
  if (code) open(code);
});
const first = codeFromHash();
if (first) open(first); else askForCode();
