// WristPilot console, "Study" page: the usability study. StudyPage reads the hash and
// mounts one view:
//   #/study                        StudiesView: list, create, import a long CSV
//   #/study/{id}                   StudyView: participants (add, edit, consent)
//   #/study/{id}/p/{pid}           RunSheetView (run_sheet.js): trials and the runner
//   #/study/{id}/p/{pid}/sus/{if}  QuestionnaireView (questionnaire_forms.js)
//   #/study/{id}/p/{pid}/tlx/{if}
//   #/study/{id}/results           ResultsView (results.js)
// The console's router remounts the page on every hash change, so each view loads what
// it shows when it mounts. Page interface (see console.js): new StudyPage(ctx),
// mount(el), unmount().

import { api, postText, onRawUnauthorized } from './api.js';
import { h, fill, showError, busy, field, errorBox } from './dom.js';
import { dateTime, date, title, plural } from './format.js';
import { crumbs, paths, parseStudyHash } from './study_util.js';
import { RunSheetView } from './run_sheet.js';
import { QuestionnaireView } from './questionnaire_forms.js';
import { ResultsView } from './results.js';

const VIEWS = {
  studies: (ctx) => new StudiesView(ctx),
  study: (ctx) => new StudyView(ctx),
  'run-sheet': (ctx) => new RunSheetView(ctx),
  form: (ctx) => new QuestionnaireView(ctx),
  results: (ctx) => new ResultsView(ctx),
};

// Counterbalancing schemes of server/study/counterbalance.py (SCHEMES), and `free`
// (server/study/store_base.py's ORDERS). A reorder keeps a scheme's blocks together.
const SCHEMES = [
  ['blocked', 'Blocked (AB / BA)', 'every course with one interface, then with the other; the interface order alternates by participant; a reorder keeps each interface block together'],
  ['abba', 'ABBA (course by course)', 'each course with both interfaces, the interface order reversing from one course to the next; a reorder keeps each course together'],
  ['free', 'Free order', 'planned as Blocked, and planned trials may then be moved anywhere on the run sheet'],
];
const AGE_BANDS = ['18-24', '25-34', '35-44', '45-54', '55-64', '65+'];
const HANDEDNESS = [['', '—'], ['right', 'Right'], ['left', 'Left'], ['ambidextrous', 'Ambidextrous']];

export class StudyPage {
  constructor(ctx) {
    this.ctx = ctx;
    this.view = null;
    this.root = null;
  }

  mount(el) {
    onRawUnauthorized(() => this.ctx.signOut('Signed out: the server no longer accepts this sign-in (a wrong or changed admin token, or the account\'s password changed). Sign in again.'));
    this.ctx.setLive('live');
    const route = parseStudyHash();
    const ctx = {
      ...this.ctx,
      route,
      go: (hash) => { location.hash = hash; },
      /** Shows a failed request as a notice; an unreachable server also dims "live". */
      fail: (what, err) => {
        if (err && err.status === 0) this.ctx.setLive('offline');
        this.ctx.notify(what ? `${what}: ${err.message || err}` : (err.message || String(err)), 'error');
      },
      reached: () => this.ctx.setLive('live'),
    };
    this.root = h('div', { className: 'sx', dataset: { view: route.view } });
    el.replaceChildren(this.root);
    this.view = VIEWS[route.view](ctx);
    this.view.mount(this.root);
  }

  unmount() {
    if (this.view) {
      try { this.view.unmount(); } catch (err) { console.error(err); }
    }
    this.view = null;
    if (this.root) this.root.remove();
    this.root = null;
  }
}

// ------------------------------------------------------------ #/study

class StudiesView {
  constructor(ctx) {
    this.ctx = ctx;
    this.alive = false;
    this.studies = [];
  }

  mount(root) {
    this.alive = true;
    this.list = h('div', { className: 'sx-study-list', 'aria-live': 'polite' }, h('p', { className: 'fine' }, 'loading…'));
    this.createError = errorBox();
    this.importError = errorBox();
    this.importResult = h('div', { className: 'sx-import-result', role: 'status' });
    const schemeHint = h('span', { className: 'sx-hint' });
    const schemeText = () => (SCHEMES.find(([value]) => value === f.scheme.value) || [])[2] || '';
    const f = this.formFields = {
      name: h('input', { id: 'st-new-name', type: 'text', maxlength: 100, required: true, autocomplete: 'off',
        placeholder: 'e.g. Watch vs remote 2024' }),
      interfaces: h('input', { id: 'st-new-interfaces', type: 'text', value: 'smartwatch, remote', autocomplete: 'off',
        autocapitalize: 'off', spellcheck: 'false' }),
      courses: h('input', { id: 'st-new-courses', type: 'text', value: 'slalom, targets, building', autocomplete: 'off',
        autocapitalize: 'off', spellcheck: 'false' }),
      penalty: h('input', { id: 'st-new-penalty', type: 'number', min: 0, max: 600, step: 0.5, value: '5', inputmode: 'decimal' }),
      scheme: h('select', { id: 'st-new-scheme', onchange: () => { schemeHint.textContent = schemeText(); } },
        SCHEMES.map(([value, label]) => h('option', { value }, label))),
      notes: h('textarea', { id: 'st-new-notes', rows: 2, maxlength: 5000 }),
      timing: h('select', { id: 'st-new-timing' },
        h('option', { value: 'course' }, 'Course: leaving the start zone to the goal (simulated courses)'),
        h('option', { value: 'manual' }, 'Manual: Start to Stop (real robots without a course model)')),
    };
    this.createButton = h('button', { id: 'st-create', type: 'submit', className: 'primary' }, 'Create study');
    const form = h('form', { className: 'sx-form', novalidate: true, onsubmit: (e) => { e.preventDefault(); this.create(); } },
      h('div', { className: 'sx-grid' },
        field('Name', f.name),
        field('Penalty per touched pin (s)', f.penalty),
        field('Interfaces', f.interfaces, 'comma-separated; the first two are compared (A vs B)'),
        field('Courses', f.courses, 'comma-separated, in the order of the Latin square'),
        h('label', { className: 'sx-field' }, h('span', { className: 'sx-label' }, 'Counterbalancing'), f.scheme, schemeHint),
        field('Timing', f.timing, 'which clock counts as the travel time; both are kept on every trial'),
        field('Notes', f.notes)),
      this.createError,
      h('div', { className: 'sx-actions' }, this.createButton));

    this.importName = h('input', { id: 'st-import-study', type: 'text', maxlength: 100, list: 'st-study-names',
      autocomplete: 'off', placeholder: 'an existing study or a new name' });
    this.importNames = h('datalist', { id: 'st-study-names' });
    this.importFile = h('input', { id: 'st-import-file', type: 'file', accept: '.csv,text/csv',
      onchange: () => this.importCsv() });
    const importCard = h('section', { className: 'card sx-card' },
      h('h2', {}, 'Import a long CSV'),
      h('p', { className: 'sx-hint' }, 'One row per trial (as the long export writes it). The import is all or nothing; ' +
        'trials already in the study are skipped, unknown participants are created.'),
      h('div', { className: 'sx-row' },
        field('Into study', this.importName), this.importNames,
        h('label', { className: 'sx-file quiet' }, 'Choose CSV file…', this.importFile)),
      this.importError, this.importResult);

    schemeHint.textContent = schemeText();
    fill(root,
      crumbs([{ label: 'Studies' }]),
      h('section', { className: 'card sx-card' }, h('h2', {}, 'Studies'), this.list),
      h('div', { className: 'sx-columns' },
        h('section', { className: 'card sx-card' }, h('h2', {}, 'New study'), form),
        importCard));
    this.load();
  }

  unmount() { this.alive = false; }

  async load() {
    let data;
    try {
      data = await api('/api/study/studies');
    } catch (err) {
      if (this.alive) fill(this.list, h('p', { className: 'sx-error' }, `Could not load the studies: ${err.message}`));
      this.ctx.fail('', err);
      return;
    }
    if (!this.alive) return;
    this.ctx.reached();
    this.studies = data.studies || [];
    fill(this.importNames, this.studies.map((s) => h('option', { value: s.name })));
    if (!this.studies.length) {
      fill(this.list, h('p', { className: 'empty' }, 'No studies yet: create one, or import a long CSV.'));
      return;
    }
    const rows = this.studies.map((s) => h('tr', {},
      h('td', {}, h('a', { className: 'sx-link-cell', href: paths.study(s.id) }, s.name)),
      h('td', {}, s.interfaces.map(title).join(' vs ')),
      h('td', {}, s.courses.map(title).join(', ')),
      h('td', { className: 'num' }, s.participants),
      h('td', { className: 'nowrap' }, date(s.created_at)),
      h('td', {}, h('a', { className: 'sx-button quiet', href: paths.results(s.id) }, 'Results'))));
    fill(this.list, h('div', { className: 'sx-table-wrap' }, h('table', { className: 'sx-table' },
      h('thead', {}, h('tr', {}, ['Study', 'Interfaces', 'Courses', 'Participants', 'Created', ''].map((t) => h('th', { scope: 'col' }, t)))),
      h('tbody', {}, rows))));
  }

  async create() {
    const f = this.formFields;
    const names = (text) => text.split(',').map((s) => s.trim()).filter(Boolean);
    const name = f.name.value.trim();
    const interfaces = names(f.interfaces.value);
    const courses = names(f.courses.value);
    const penalty = Number(f.penalty.value);
    let problem = '';
    if (!name) problem = 'Name: give the study a name.';
    else if (interfaces.length < 2) problem = 'Interfaces: a comparison needs at least two, separated by commas.';
    else if (!courses.length) problem = 'Courses: at least one course is needed.';
    else if (f.penalty.value.trim() === '' || !Number.isFinite(penalty) || penalty < 0 || penalty > 600) {
      problem = 'Penalty per pin: a number of seconds from 0 to 600.';
    }
    if (problem) { showError(this.createError, new Error(problem)); return; }
    showError(this.createError, null);
    await busy(this.createButton, async () => {
      try {
        const study = await api('/api/study/studies', { method: 'POST', body: {
          name, interfaces, courses, penalty_per_pin_s: penalty, counterbalancing: f.scheme.value, notes: f.notes.value,
          timing: f.timing.value } });
        this.ctx.notify(`Study “${study.name}” created.`);
        this.ctx.go(paths.study(study.id));
      } catch (err) {
        showError(this.createError, err);
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }

  async importCsv() {
    const file = this.importFile.files && this.importFile.files[0];
    if (!file) return;
    showError(this.importError, null);
    fill(this.importResult);
    const study = this.importName.value.trim();
    try {
      if (!study) throw new Error('Into study: enter the name of the study to import into (a new name creates it).');
      const text = await file.text();
      const res = await postText(`/api/study/import?study=${encodeURIComponent(study)}`, text);
      if (!this.alive) return;
      fill(this.importResult,
        h('p', {}, `Imported ${file.name} into “${res.study.name}”: `,
          h('b', { dataset: { role: 'added' } }, `${plural(res.added, 'trial')} added`), ', ',
          `${res.skipped} skipped (already there), ${plural(res.participants_created, 'participant')} created.`),
        h('a', { className: 'sx-button quiet', href: paths.study(res.study.id) }, `Open ${res.study.name}`));
      this.load();
    } catch (err) {
      showImportError(this.importError, file.name, err);
    } finally {
      this.importFile.value = '';
    }
  }
}

/** A refused import in plain words, with the row and column the server named. */
function showImportError(node, fileName, err) {
  const body = err.body || {};
  node.replaceChildren();
  node.append(`${fileName} was not imported (nothing was changed). `);
  if (body.row != null && body.column != null) {
    const where = body.row === 0 ? 'Header row' : `Row ${body.row} (spreadsheet row ${body.row + 1})`;
    node.append(h('b', { dataset: { role: 'where' } }, `${where}, column ${body.column || '—'}: `));
  }
  // The server's message without its own "row N ..., column C:" prefix, shown above.
  node.append(body.message || err.message || String(err));
  node.hidden = false;
}

// ------------------------------------------------------------ #/study/{id}

class StudyView {
  constructor(ctx) {
    this.ctx = ctx;
    this.studyId = ctx.route.studyId;
    this.alive = false;
    this.study = null;
    this.participants = [];
    this.editing = null;   // participant being edited, or null for a new one
  }

  mount(root) {
    this.alive = true;
    this.root = root;
    this.head = h('div', { className: 'sx-head' });
    this.crumbBar = crumbs([{ label: 'Studies', href: paths.studies() }, { label: '…' }]);
    this.table = h('div', { className: 'sx-table-wrap' }, h('p', { className: 'fine' }, 'loading…'));
    this.formCard = h('section', { className: 'card sx-card', id: 'sp-form-card' });
    fill(root, this.crumbBar, this.head,
      h('section', { className: 'card sx-card' },
        h('div', { className: 'card-head' }, h('h2', {}, 'Participants'),
          h('button', { type: 'button', className: 'quiet', id: 'sp-new', onclick: () => this.editForm(null) }, 'Add participant')),
        this.table),
      this.formCard);
    this.editForm(null);
    this.load();
  }

  unmount() { this.alive = false; }

  async load() {
    let study, list;
    try {
      [study, list] = await Promise.all([
        api(`/api/study/studies/${this.studyId}`),
        api(`/api/study/studies/${this.studyId}/participants`),
      ]);
    } catch (err) {
      if (!this.alive) return;
      fill(this.table, h('p', { className: 'sx-error' }, err.status === 404
        ? `Study ${this.studyId} does not exist.` : `Could not load the study: ${err.message}`));
      this.ctx.fail('', err);
      return;
    }
    if (!this.alive) return;
    this.ctx.reached();
    this.study = study;
    this.participants = list.participants || [];
    this.crumbBar.replaceWith(this.crumbBar = crumbs([{ label: 'Studies', href: paths.studies() }, { label: study.name }]));
    this.renderHead();
    this.renderTable();
  }

  renderHead() {
    const s = this.study;
    const notes = h('textarea', { id: 'sp-notes', rows: 2, maxlength: 5000, value: s.notes || '' });
    const save = h('button', { type: 'button', className: 'quiet', onclick: () => busy(save, async () => {
      try {
        this.study = await api(`/api/study/studies/${s.id}`, { method: 'PATCH', body: { notes: notes.value } });
        this.ctx.notify('Study notes saved.');
      } catch (err) { this.ctx.fail('Notes not saved', err); }
    }) }, 'Save notes');
    fill(this.head,
      h('div', { className: 'sx-title' },
        h('h1', {}, s.name),
        h('p', { className: 'sx-meta' },
          `${s.interfaces.map(title).join(' vs ')} · ${s.courses.map(title).join(', ')} · ` +
          `${s.penalty_per_pin_s} s per touched pin · ${s.counterbalancing} counterbalancing`)),
      h('a', { className: 'primary sx-button', id: 'sp-results', href: paths.results(s.id) }, 'Results'),
      h('details', { className: 'sx-notes' }, h('summary', {}, 'Study notes'),
        h('div', { className: 'sx-row' }, field('Notes', notes), save)));
  }

  renderTable() {
    if (!this.participants.length) {
      fill(this.table, h('p', { className: 'empty' }, 'No participants yet: add the first one below.'));
      return;
    }
    const rows = this.participants.map((p) => {
      const t = p.trials || {};
      const done = t.completed || 0;
      const total = done + (t.planned || 0) + (t.running || 0);
      const extra = [t.running ? `${t.running} running` : '', t.aborted ? `${t.aborted} aborted` : '',
        t.interrupted ? `${t.interrupted} interrupted` : ''].filter(Boolean).join(', ');
      const consent = p.consent_at
        ? h('span', { className: 'sx-consent yes', title: `recorded ${dateTime(p.consent_at)}` }, '✓ given')
        : h('span', { className: 'sx-consent-cell' }, h('span', { className: 'sx-consent no' }, 'not recorded'),
          h('button', { type: 'button', className: 'quiet sp-consent', onclick: (e) => this.recordConsent(p, e.currentTarget) },
            'Record consent'));
      return h('tr', { dataset: { participant: p.code } },
        h('th', { scope: 'row' }, p.code),
        h('td', {}, p.age_band || '—'),
        h('td', {}, p.handedness ? title(p.handedness) : '—'),
        h('td', {}, p.prior_experience || '—'),
        h('td', {}, consent),
        h('td', {},
          h('div', { className: 'sx-progress', role: 'img', 'aria-label': `${done} of ${total} trials done` },
            h('span', { style: `width: ${total ? Math.round(100 * done / total) : 0}%` })),
          h('span', { className: 'sx-progress-text' }, `${done} / ${total} done`),
          extra ? h('span', { className: 'fine' }, ` · ${extra}`) : null),
        h('td', { className: 'sx-cell-actions' },
          h('a', { className: 'primary sx-button sp-runsheet', href: paths.runSheet(this.studyId, p.id) }, 'Run sheet'),
          h('button', { type: 'button', className: 'quiet sp-edit', onclick: () => this.editForm(p) }, 'Edit')));
    });
    fill(this.table, h('table', { className: 'sx-table', id: 'sp-participants' },
      h('thead', {}, h('tr', {}, ['Code', 'Age band', 'Hand', 'Experience', 'Consent', 'Trials', ''].map((x) => h('th', { scope: 'col' }, x)))),
      h('tbody', {}, rows)));
  }

  async recordConsent(p, button) {
    await busy(button, async () => {
      try {
        await api(`/api/study/participants/${p.id}`, { method: 'PATCH', body: { consent: true } });
        this.ctx.notify(`Consent of ${p.code} recorded.`);
        await this.load();
      } catch (err) { this.ctx.fail(`Consent of ${p.code} not recorded`, err); }
    });
  }

  /** The add form (p null) or the edit form of participant p. */
  async editForm(p) {
    this.editing = p;
    let identity = { name: '', contact: '' };
    if (p) {
      try { identity = await api(`/api/study/participants/${p.id}/identity`); } catch (err) {
        this.ctx.fail(`Identity of ${p.code}`, err);
      }
      if (!this.alive || this.editing !== p) return;
    }
    const f = {
      code: h('input', { id: 'sp-code', type: 'text', maxlength: 32, autocomplete: 'off', autocapitalize: 'characters',
        spellcheck: 'false', placeholder: 'automatic (P01, P02…)', disabled: Boolean(p), value: p ? p.code : '' }),
      age: h('input', { id: 'sp-age', type: 'text', maxlength: 16, list: 'sp-age-bands', autocomplete: 'off',
        value: (p && p.age_band) || '' }),
      hand: h('select', { id: 'sp-hand' }, HANDEDNESS.map(([value, label]) =>
        h('option', { value, selected: Boolean(p) && (p.handedness || '') === value }, label))),
      experience: h('input', { id: 'sp-experience', type: 'text', maxlength: 200, autocomplete: 'off',
        placeholder: 'e.g. none, video games, drones', value: (p && p.prior_experience) || '' }),
      consent: h('input', { id: 'sp-consent', type: 'checkbox', checked: Boolean(p && p.consent_at) }),
      name: h('input', { id: 'sp-name', type: 'text', maxlength: 200, autocomplete: 'off', value: identity.name || '' }),
      contact: h('input', { id: 'sp-contact', type: 'text', maxlength: 200, autocomplete: 'off', value: identity.contact || '' }),
      notes: h('textarea', { id: 'sp-pnotes', rows: 2, maxlength: 5000, value: (p && p.notes) || '' }),
    };
    const error = errorBox();
    const submit = h('button', { id: 'sp-submit', type: 'submit', className: 'primary' }, p ? `Save ${p.code}` : 'Add participant');
    const form = h('form', { className: 'sx-form', novalidate: true, onsubmit: (e) => { e.preventDefault(); this.save(p, f, error, submit); } },
      h('div', { className: 'sx-grid' },
        field('Code', f.code, p ? 'codes do not change' : 'leave empty for the next free number'),
        field('Age band', f.age), h('datalist', { id: 'sp-age-bands' }, AGE_BANDS.map((b) => h('option', { value: b }))),
        field('Handedness', f.hand),
        field('Prior experience', f.experience)),
      h('label', { className: 'sx-check' }, f.consent,
        h('span', {}, 'Informed consent given', h('span', { className: 'sx-hint' },
          p && p.consent_at ? ` (recorded ${dateTime(p.consent_at)}; unticking withdraws it, trials already run are kept)`
            : ' (the time is recorded; trials cannot start without it)'))),
      h('fieldset', { className: 'sx-identity' },
        h('legend', {}, 'Identifying details — optional, kept apart, not exported'),
        h('div', { className: 'sx-grid' }, field('Name', f.name), field('Contact', f.contact))),
      field('Notes', f.notes),
      error,
      h('div', { className: 'sx-actions' }, submit,
        p ? h('button', { type: 'button', className: 'quiet', onclick: () => this.editForm(null) }, 'Cancel') : null));
    fill(this.formCard, h('h2', {}, p ? `Edit participant ${p.code}` : 'Add a participant'), form);
    if (p) { this.formCard.scrollIntoView({ block: 'nearest' }); f.age.focus(); }
  }

  async save(p, f, error, submit) {
    showError(error, null);
    const body = {
      age_band: f.age.value.trim(), handedness: f.hand.value, prior_experience: f.experience.value.trim(),
      consent: f.consent.checked, name: f.name.value.trim(), contact: f.contact.value.trim(), notes: f.notes.value,
    };
    await busy(submit, async () => {
      try {
        if (p) {
          const saved = await api(`/api/study/participants/${p.id}`, { method: 'PATCH', body });
          this.ctx.notify(`${saved.code} saved.`);
        } else {
          const code = f.code.value.trim();
          const saved = await api(`/api/study/studies/${this.studyId}/participants`, { method: 'POST',
            body: { ...body, code: code || null } });
          this.ctx.notify(`Participant ${saved.code} added${saved.consent_at ? ' with consent' : ' (no consent yet)'}.`);
        }
        await this.load();
        this.editForm(null);
      } catch (err) {
        showError(error, err);
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }
}
