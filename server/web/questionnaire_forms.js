// WristPilot console, study: the questionnaire forms a participant fills in after an
// interface block (#/study/{id}/p/{pid}/sus/{interface} and .../tlx/{interface}), and
// the parts the participant's own page (participant_form.js) shares with it.
// SUS: ten items answered 1..5. NASA-TLX as its procedure has it: six ratings 0..100 in
// steps of 5 whose sliders start unset (an untouched slider is no answer), then the 15
// pairwise comparisons in the participant's own random order and sides, drawn once by
// the server and kept (GET .../questionnaires/forms), so a reload shows the same order.
// The texts, subscales and pair keys come from the server, so the forms cannot drift
// from the scoring. Missing answers are named before anything is sent; the server's
// refusal is shown too. A half-filled form is kept as a draft in this browser's
// localStorage (per participant, interface and instrument) until it is saved or
// skipped. From the form the experimenter can also skip it with a reason, or make a
// code that opens it on the participant's tablet.

import { api } from './api.js';
import { h, fill, showError, busy, errorBox, field } from './dom.js';
import { title, num, dateTime } from './format.js';
import { crumbs, paths, INSTRUMENT_TITLES } from './study_util.js';

const DRAFT_PREFIX = 'wristpilot.draft';
const LINK_POLL_MS = 3000;

// The unset slider's thumb is not drawn: a thumb resting mid-scale would be read as a
// suggested answer (the paper form has no mark until the participant makes one).
const UNSET_STYLE = `
.sq-slider.unset::-webkit-slider-thumb { opacity: 0; }
.sq-slider.unset::-moz-range-thumb { opacity: 0; }
.sq-link-code { font-family: var(--mono); font-size: 28px; font-weight: 700; letter-spacing: 0.08em; }
.sq-extra { display: flex; flex-direction: column; gap: 10px; }
.sq-skip-form, .sq-link { display: flex; flex-direction: column; gap: 8px; }
`;

export function installFormStyle(doc = document) {
  if (doc.getElementById('sq-form-style')) return;
  const style = doc.createElement('style');
  style.id = 'sq-form-style';
  style.textContent = UNSET_STYLE;
  doc.head.append(style);
}

// ------------------------------------------------------------ drafts

/** The localStorage key of a form's draft. */
export function draftKey(participantId, iface, instrument) {
  return `${DRAFT_PREFIX}.${participantId}.${encodeURIComponent(iface)}.${instrument}`;
}

export function loadDraft(key) {
  try {
    const text = localStorage.getItem(key);
    const draft = text ? JSON.parse(text) : null;
    return draft && typeof draft === 'object' ? draft : null;
  } catch { return null; }
}

export function saveDraft(key, draft) {
  try { localStorage.setItem(key, JSON.stringify(draft)); } catch { /* private mode, full: no draft */ }
}

export function clearDraft(key) {
  try { localStorage.removeItem(key); } catch { /* ignore */ }
}

// ------------------------------------------------------------ run sheet hook

/** Where a run sheet's questionnaire entry stands: 'answered', 'skipped', 'due' (the
 *  block is done and the next Start waits for it) or 'later'. */
export function questionnaireState(q) {
  if (q.status) return q.status;
  if (q.answered) return 'answered';
  if (q.skipped) return 'skipped';
  return q.due ? 'due' : 'later';
}

export const STATE_LABELS = { answered: 'answered', skipped: 'skipped', due: 'due now', later: 'after the block' };

/** "Items 4, 7 and 10" */
function listing(numbers) {
  if (numbers.length === 1) return String(numbers[0]);
  return `${numbers.slice(0, -1).join(', ')} and ${numbers[numbers.length - 1]}`;
}

// ------------------------------------------------------------ the console's form page

export class QuestionnaireView {
  constructor(ctx) {
    this.ctx = ctx;
    this.route = ctx.route;
    this.alive = false;
  }

  mount(root) {
    this.alive = true;
    this.root = root;
    installFormStyle();
    fill(root, crumbs([{ label: 'Studies', href: paths.studies() }, { label: '…' }]), h('p', { className: 'fine' }, 'loading…'));
    this.load();
  }

  unmount() {
    this.alive = false;
    clearTimeout(this.pollTimer);
  }

  async load() {
    const { participantId, instrument, iface } = this.route;
    let forms, sheet, status;
    try {
      [forms, sheet, status] = await Promise.all([
        api(`/api/study/participants/${participantId}/questionnaires/forms`),
        api(`/api/study/participants/${participantId}/run-sheet`),
        api(`/api/study/participants/${participantId}/questionnaires/status`)]);
    } catch (err) {
      if (!this.alive) return;
      fill(this.root, h('p', { className: 'sx-error' }, `Could not open the form: ${err.message}`));
      this.ctx.fail('', err);
      return;
    }
    if (!this.alive) return;
    this.ctx.reached();
    const { study, participant } = sheet;
    this.sheetPath = paths.runSheet(study.id, participant.id);
    const name = `${INSTRUMENT_TITLES[instrument]} for ${title(iface)}`;
    this.name = name;
    const head = [
      crumbs([{ label: 'Studies', href: paths.studies() }, { label: study.name, href: paths.study(study.id) },
        { label: `${participant.code} run sheet`, href: this.sheetPath }, { label: name }]),
      h('div', { className: 'sx-head' }, h('div', { className: 'sx-title' },
        h('h1', {}, name), h('p', { className: 'sx-meta' },
          `Participant ${participant.code} · ${study.name} · answer about the ${title(iface)} just used`))),
    ];
    if (!study.interfaces.includes(iface)) {
      fill(this.root, ...head, h('p', { className: 'sx-error' }, `${iface} is not an interface of ${study.name}.`));
      return;
    }
    const entry = status.questionnaires.find((q) => q.interface === iface && q.instrument === instrument);
    const state = entry ? questionnaireState(entry) : 'later';
    this.key = draftKey(participantId, iface, instrument);
    const draft = loadDraft(this.key);
    const form = instrument === 'sus' ? new SusForm(forms.sus) : new TlxForm(forms.tlx);
    form.onchange = () => saveDraft(this.key, form.snapshot());
    this.error = errorBox('sq-error');
    this.submitButton = h('button', { type: 'submit', className: 'primary sq-submit', id: 'sq-submit' }, `Save ${INSTRUMENT_TITLES[instrument]}`);
    this.form = form;
    const rendered = form.render();
    const restored = draft ? form.restore(draft) : false;
    fill(this.root, ...head,
      state === 'answered'
        ? h('p', { className: 'sx-note' }, 'This form was answered already; saving again keeps both, and the new answers count.')
        : null,
      state === 'skipped'
        ? h('p', { className: 'sx-note', id: 'sq-skipped' }, `This form was skipped: ${entry.skip_reason}. Answers saved now count instead.`)
        : null,
      restored ? h('p', { className: 'sx-note', id: 'sq-draft-note' }, 'The answers given so far were kept from before the page was left; carry on where it stopped.') : null,
      h('form', { className: `card sq-form sq-${instrument}`, id: `sq-${instrument}`, novalidate: true,
        onsubmit: (e) => { e.preventDefault(); this.submit(); } },
      rendered,
      h('div', { className: 'sq-footer' }, this.error,
        h('div', { className: 'sx-actions' }, this.submitButton,
          h('a', { className: 'quiet sx-button', href: this.sheetPath }, 'Back to the run sheet')))),
      this.extras(state));
  }

  /** Skip with a reason, and the participant's tablet. */
  extras(state) {
    const reason = h('input', { id: 'sq-skip-reason', type: 'text', maxlength: 1000, autocomplete: 'off',
      placeholder: 'e.g. the participant had to leave' });
    const skipError = errorBox('sq-skip-error');
    const skipButton = h('button', { type: 'submit', className: 'quiet', id: 'sq-skip' }, 'Skip this form');
    const skip = state === 'answered' ? null : h('details', { className: 'card sq-skip', id: 'sq-skip-box' },
      h('summary', {}, 'Skip this form…'),
      h('form', { className: 'sq-skip-form', novalidate: true, onsubmit: (e) => { e.preventDefault(); this.skip(reason, skipError, skipButton); } },
        h('p', { className: 'sx-hint' }, 'A skipped form no longer holds up the next trial. The reason is kept with the run sheet and in the audit trail.'),
        field('Reason for skipping', reason), h('div', { className: 'sx-actions' }, skipButton), skipError));
    this.linkBox = h('div', { className: 'sq-link', id: 'sq-link' });
    const linkError = errorBox('sq-link-error');
    const linkButton = h('button', { type: 'button', className: 'quiet', id: 'sq-make-link',
      onclick: (e) => this.makeLink(e.currentTarget, linkError) }, 'Open on the participant’s tablet…');
    const link = h('div', { className: 'card sq-link-card' },
      h('h2', {}, 'Participant’s tablet'),
      h('p', { className: 'sx-hint' }, 'A code that opens only this form on another tablet, and submits it once. It stops working once the form is submitted, saved or skipped here, or after 30 minutes.'),
      h('div', { className: 'sx-actions' }, linkButton), linkError, this.linkBox);
    return h('div', { className: 'sq-extra' }, link, skip);
  }

  async submit() {
    const missing = this.form.missing();
    if (missing) {
      showError(this.error, new Error(missing.message));
      this.form.mark(missing);
      return;
    }
    this.form.mark(null);
    showError(this.error, null);
    const { participantId, instrument, iface } = this.route;
    await busy(this.submitButton, async () => {
      try {
        const saved = await api(`/api/study/participants/${participantId}/questionnaires/answers`, { method: 'POST',
          body: { interface: iface, instrument, answers: this.form.answers() } });
        clearDraft(this.key);
        const score = instrument === 'sus' ? `score ${num(saved.score, 1)}`
          : `raw ${num(saved.score, 1)}${saved.weighted_score != null ? `, weighted ${num(saved.weighted_score, 1)}` : ''}`;
        this.ctx.notify(`${INSTRUMENT_TITLES[instrument]} for ${title(iface)} saved (${score}).`);
        this.ctx.go(this.sheetPath);
      } catch (err) {
        showError(this.error, new Error(`The server did not save the form: ${err.message}`));
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }

  async skip(reasonInput, error, button) {
    const reason = reasonInput.value.trim();
    if (!reason) {
      showError(error, new Error('Reason: say why the form is skipped; it is kept with the run sheet.'));
      reasonInput.focus();
      return;
    }
    showError(error, null);
    const { participantId, instrument, iface } = this.route;
    await busy(button, async () => {
      try {
        await api(`/api/study/participants/${participantId}/questionnaires/skips`, { method: 'POST',
          body: { interface: iface, instrument, reason } });
        clearDraft(this.key);
        this.ctx.notify(`${this.name} skipped: ${reason}`);
        this.ctx.go(this.sheetPath);
      } catch (err) {
        showError(error, err);
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }

  async makeLink(button, error) {
    const { participantId, instrument, iface } = this.route;
    showError(error, null);
    await busy(button, async () => {
      try {
        const link = await api(`/api/study/participants/${participantId}/questionnaires/links`, { method: 'POST',
          body: { interface: iface, instrument } });
        const url = `${location.origin}${link.path}`;
        fill(this.linkBox,
          h('p', {}, 'On the participant’s tablet, open ', h('b', {}, `${location.origin}/form/`), ' and enter the code:'),
          h('p', { className: 'sq-link-code', id: 'sq-link-code' }, link.code),
          h('p', { className: 'sx-hint' }, 'Or open this link there: ', h('span', { id: 'sq-link-url' }, url),
            ` · valid until ${dateTime(link.expires_at)}. A new code replaces this one.`),
          h('p', { className: 'sx-hint', id: 'sq-link-state' }, 'Waiting for the participant to submit…'));
        button.textContent = 'Make a new code';
        this.pollSubmitted();
      } catch (err) {
        showError(error, err);
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }

  /** While a participant link is out, back to the run sheet once the form is in. */
  pollSubmitted() {
    clearTimeout(this.pollTimer);
    const { participantId, instrument, iface } = this.route;
    const check = async () => {
      if (!this.alive) return;
      try {
        const status = await api(`/api/study/participants/${participantId}/questionnaires/status`);
        const q = status.questionnaires.find((x) => x.interface === iface && x.instrument === instrument);
        if (q && q.answered && this.alive && this.linkBox.isConnected) {
          clearDraft(this.key);
          this.ctx.notify(`${this.name} submitted on the participant’s tablet.`);
          this.ctx.go(this.sheetPath);
          return;
        }
      } catch { /* the next poll tries again */ }
      if (this.alive) this.pollTimer = setTimeout(check, LINK_POLL_MS);
    };
    this.pollTimer = setTimeout(check, LINK_POLL_MS);
  }
}

// ------------------------------------------------------------ SUS

export class SusForm {
  constructor(spec) {
    this.spec = spec;       // {items, min, max, anchors: {min, max}}
    this.rows = [];
    this.onchange = null;
  }

  render() {
    const { items, min, max, anchors } = this.spec;
    const values = [];
    for (let v = min; v <= max; v++) values.push(v);
    const list = h('ol', { className: 'sq-sus-items' });
    items.forEach((text, i) => {
      const n = i + 1;
      const options = values.map((v) => h('label', { className: 'sq-option' },
        h('input', { type: 'radio', name: `sus-${n}`, value: String(v), id: `sus-${n}-${v}`,
          onchange: () => { row.classList.remove('sq-missing'); if (this.onchange) this.onchange(); } }),
        h('span', { className: 'sq-option-num' }, String(v)),
        v === min ? h('span', { className: 'sx-visually-hidden' }, ` (${anchors.min})`) : null,
        v === max ? h('span', { className: 'sx-visually-hidden' }, ` (${anchors.max})`) : null));
      const row = h('li', { className: 'sq-item', dataset: { item: String(n) } },
        h('fieldset', {},
          h('legend', {}, h('span', { className: 'sq-item-num' }, `${n}.`), ' ', text),
          h('div', { className: 'sq-scale' }, options),
          h('div', { className: 'sq-anchors', 'aria-hidden': 'true' }, h('span', {}, anchors.min), h('span', {}, anchors.max))));
      this.rows.push(row);
      list.append(row);
    });
    return h('div', {}, h('p', { className: 'sx-hint' },
      `For each statement, choose from ${min} (${anchors.min.toLowerCase()}) to ${max} (${anchors.max.toLowerCase()}). ` +
      'Answer every item; if unsure, choose the middle.'), list);
  }

  value(n) {
    const checked = this.rows[n - 1].querySelector('input:checked');
    return checked ? Number(checked.value) : null;
  }

  missing() {
    const gaps = this.rows.map((_, i) => i + 1).filter((n) => this.value(n) == null);
    if (!gaps.length) return null;
    const message = gaps.length === 1 ? `Item ${gaps[0]} is not answered.` : `Items ${listing(gaps)} are not answered.`;
    return { message, items: gaps };
  }

  mark(missing) {
    const gaps = new Set(missing ? missing.items : []);
    this.rows.forEach((row, i) => row.classList.toggle('sq-missing', gaps.has(i + 1)));
    if (missing) {
      const first = this.rows[missing.items[0] - 1];
      first.scrollIntoView({ block: 'center' });
      first.querySelector('input').focus({ preventScroll: true });
    }
  }

  answers() {
    return { items: this.rows.map((_, i) => this.value(i + 1)) };
  }

  snapshot() { return this.answers(); }

  /** Puts a draft's answers back; true if any was. */
  restore(draft) {
    const items = Array.isArray(draft.items) ? draft.items : [];
    let any = false;
    items.forEach((value, i) => {
      const input = i < this.rows.length && Number.isInteger(value)
        ? this.rows[i].querySelector(`input[value="${value}"]`) : null;
      if (input) { input.checked = true; any = true; }
    });
    return any;
  }
}

// ------------------------------------------------------------ NASA-TLX

export class TlxForm {
  constructor(spec) {
    // {subscales: [{key, label, description, low, high}], min, max, step,
    //  pairs: [{position, key, first, second}] in the order and sides to show}
    this.spec = spec;
    this.ratings = {};      // key -> value, only once the slider was set: no default
    this.sliders = {};
    this.choices = {};      // pair key -> winner
    this.pairRows = [];
    this.onchange = null;
  }

  label(key) {
    const s = this.spec.subscales.find((x) => x.key === key);
    return s ? s.label : key;
  }

  changed() { if (this.onchange) this.onchange(); }

  render() {
    const { subscales, min, max, step, pairs } = this.spec;
    const ratingList = h('ol', { className: 'sq-tlx-ratings' });
    for (const s of subscales) {
      const output = h('output', { className: 'sq-value', id: `tlx-${s.key}-value` }, 'not rated');
      // A range input always holds some value; it is no answer until moved (`unset`).
      const slider = h('input', { type: 'range', min, max, step, value: String((min + max) / 2), id: `tlx-${s.key}`,
        className: 'sq-slider unset', 'aria-describedby': `tlx-${s.key}-desc`, 'aria-valuetext': 'not rated',
        dataset: { rated: 'false' } });
      const set = () => {
        this.rate(s.key);
        this.changed();
      };
      // A tap on the thumb where it already is fires no input event: pointerup counts too,
      // and so do the slider's own keys (not Tab, which only moves the focus here).
      for (const type of ['input', 'change', 'pointerup']) slider.addEventListener(type, set);
      slider.addEventListener('keyup', (e) => {
        if (/^(Arrow|Home$|End$|Page)/.test(e.key)) set();
      });
      const row = h('li', { className: 'sq-item sq-rating', dataset: { subscale: s.key } },
        h('div', { className: 'sq-rating-head' },
          h('label', { for: `tlx-${s.key}`, className: 'sq-rating-label' }, s.label), output),
        h('p', { className: 'sq-desc', id: `tlx-${s.key}-desc` }, s.description),
        slider,
        h('div', { className: 'sq-ticks', 'aria-hidden': 'true', style: `--intervals: ${Math.round((max - min) / step)}` }),
        h('div', { className: 'sq-anchors', 'aria-hidden': 'true' }, h('span', {}, s.low), h('span', {}, s.high)));
      this.sliders[s.key] = { slider, row, output };
      ratingList.append(row);
    }
    const pairList = h('ol', { className: 'sq-pairs', id: 'sq-pairs' });
    pairs.forEach((pair, i) => {
      const buttons = [pair.first, pair.second].map((key) => h('button', { type: 'button', className: 'sq-pick',
        'aria-pressed': 'false', dataset: { pick: key }, onclick: () => { this.pick(pair, key, row); this.changed(); } }, this.label(key)));
      const row = h('li', { className: 'sq-item sq-pair', dataset: { pair: pair.key, first: pair.first, second: pair.second } },
        h('span', { className: 'sq-pair-num' }, `${i + 1} / ${pairs.length}`),
        h('div', { className: 'sq-pair-buttons', role: 'group', 'aria-label': `Comparison ${i + 1}: ${this.label(pair.first)} or ${this.label(pair.second)}` },
          buttons[0], h('span', { className: 'sq-or', 'aria-hidden': 'true' }, 'or'), buttons[1]));
      this.pairRows.push({ pair, row });
      pairList.append(row);
    });
    return h('div', {},
      h('h2', { className: 'sq-part' }, 'Part 1 · Ratings'),
      h('p', { className: 'sx-hint' }, `Tap each line at the point that matches the task (${min} to ${max}, in steps of ${step}). ` +
        'A rating counts once its slider has been touched.'),
      ratingList,
      h('h2', { className: 'sq-part' }, 'Part 2 · Which contributed more to the workload?'),
      h('p', { className: 'sx-hint' }, 'For each pair, tap the one that was the more important source of workload in this task.'),
      pairList);
  }

  /** The slider of `key` counts as answered with its current value. */
  rate(key) {
    const { slider, row, output } = this.sliders[key];
    this.ratings[key] = Number(slider.value);
    slider.classList.remove('unset');
    slider.dataset.rated = 'true';
    output.textContent = slider.value;
    slider.setAttribute('aria-valuetext', slider.value);
    row.classList.remove('sq-missing');
  }

  pick(pair, key, row) {
    this.choices[pair.key] = key;
    for (const b of row.querySelectorAll('.sq-pick')) b.setAttribute('aria-pressed', String(b.dataset.pick === key));
    row.classList.remove('sq-missing');
  }

  missing() {
    const ratings = this.spec.subscales.filter((s) => this.ratings[s.key] == null);
    const pairs = this.pairRows.map(({ pair }, i) => ({ pair, n: i + 1 })).filter(({ pair }) => !this.choices[pair.key]);
    if (!ratings.length && !pairs.length) return null;
    const parts = [];
    if (ratings.length) parts.push(`${ratings.length === 1 ? 'Rating' : 'Ratings'} not set: ${ratings.map((s) => s.label).join(', ')}.`);
    if (pairs.length) {
      const shown = pairs.slice(0, 3).map(({ pair, n }) => `${n} (${this.label(pair.first)} or ${this.label(pair.second)})`);
      parts.push(`${pairs.length === 1 ? 'Comparison' : 'Comparisons'} not chosen: ${shown.join(', ')}${pairs.length > 3 ? ` and ${pairs.length - 3} more` : ''}.`);
    }
    return { message: parts.join(' '), ratings: ratings.map((s) => s.key), pairs: pairs.map(({ pair }) => pair.key) };
  }

  mark(missing) {
    const ratings = new Set(missing ? missing.ratings : []);
    const pairs = new Set(missing ? missing.pairs : []);
    for (const [key, { row }] of Object.entries(this.sliders)) row.classList.toggle('sq-missing', ratings.has(key));
    for (const { pair, row } of this.pairRows) row.classList.toggle('sq-missing', pairs.has(pair.key));
    if (missing) {
      const first = missing.ratings.length ? this.sliders[missing.ratings[0]].row
        : this.pairRows.find(({ pair }) => pair.key === missing.pairs[0]).row;
      first.scrollIntoView({ block: 'center' });
    }
  }

  /** Ratings as set; the choices in the order they were shown (the server keeps that
   *  order beside them). */
  answers() {
    const pairs = {};
    for (const { pair } of this.pairRows) if (this.choices[pair.key]) pairs[pair.key] = this.choices[pair.key];
    return { ratings: { ...this.ratings }, pairs };
  }

  snapshot() { return this.answers(); }

  restore(draft) {
    let any = false;
    const { min, max, step } = this.spec;
    for (const [key, value] of Object.entries(draft.ratings || {})) {
      if (!this.sliders[key] || !Number.isInteger(value) || value < min || value > max || (value - min) % step) continue;
      this.sliders[key].slider.value = String(value);
      this.rate(key);
      any = true;
    }
    for (const { pair, row } of this.pairRows) {
      const pick = draft.pairs ? draft.pairs[pair.key] : null;
      if (pick === pair.first || pick === pair.second) { this.pick(pair, pick, row); any = true; }
    }
    return any;
  }
}
