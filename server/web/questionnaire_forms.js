// WristPilot console, study: the questionnaire forms a participant fills in after an
// interface block (#/study/{id}/p/{pid}/sus/{interface} and .../tlx/{interface}).
// SUS: ten items answered 1..5. NASA-TLX: six ratings 0..100 in steps of 5, then the 15
// pairwise comparisons. The texts, subscales and pair keys come from the server
// (GET /api/study/questionnaire-forms), so the forms cannot drift from the scoring.
// Missing answers are named before anything is sent; the server's refusal is shown too.

import { api } from './api.js';
import { h, fill, showError, busy, crumbs, errorBox, paths, title, num, INSTRUMENT_TITLES } from './study_util.js';

let formsCache = null;

function loadForms() {
  if (!formsCache) formsCache = api('/api/study/questionnaire-forms').catch((err) => { formsCache = null; throw err; });
  return formsCache;
}

/** "Items 4, 7 and 10" */
function listing(numbers) {
  if (numbers.length === 1) return String(numbers[0]);
  return `${numbers.slice(0, -1).join(', ')} and ${numbers[numbers.length - 1]}`;
}

export class QuestionnaireView {
  constructor(ctx) {
    this.ctx = ctx;
    this.route = ctx.route;
    this.alive = false;
  }

  mount(root) {
    this.alive = true;
    this.root = root;
    fill(root, crumbs([{ label: 'Studies', href: paths.studies() }, { label: '…' }]), h('p', { className: 'fine' }, 'loading…'));
    this.load();
  }

  unmount() { this.alive = false; }

  async load() {
    const { participantId, instrument, iface } = this.route;
    let forms, sheet;
    try {
      [forms, sheet] = await Promise.all([loadForms(), api(`/api/study/participants/${participantId}/run-sheet`)]);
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
    const answered = sheet.questionnaires.find((q) => q.interface === iface && q.instrument === instrument);
    const form = instrument === 'sus' ? new SusForm(forms.sus) : new TlxForm(forms.tlx);
    this.error = errorBox('sq-error');
    this.submitButton = h('button', { type: 'submit', className: 'primary sq-submit', id: 'sq-submit' }, `Save ${INSTRUMENT_TITLES[instrument]}`);
    this.form = form;
    fill(this.root, ...head,
      answered && answered.answered
        ? h('p', { className: 'sx-note' }, 'This form was answered already; saving again keeps both, and the new answers count.')
        : null,
      h('form', { className: `card sq-form sq-${instrument}`, id: `sq-${instrument}`, novalidate: true,
        onsubmit: (e) => { e.preventDefault(); this.submit(); } },
      form.render(),
      h('div', { className: 'sq-footer' }, this.error,
        h('div', { className: 'sx-actions' }, this.submitButton,
          h('a', { className: 'quiet sx-button', href: this.sheetPath }, 'Back to the run sheet')))));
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
        const saved = await api(`/api/study/participants/${participantId}/questionnaires`, { method: 'POST',
          body: { interface: iface, instrument, answers: this.form.answers() } });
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
}

// ------------------------------------------------------------ SUS

class SusForm {
  constructor(spec) {
    this.spec = spec;       // {items, min, max, anchors: {min, max}}
    this.rows = [];
  }

  render() {
    const { items, min, max, anchors } = this.spec;
    const values = [];
    for (let v = min; v <= max; v++) values.push(v);
    const list = h('ol', { className: 'sq-sus-items' });
    items.forEach((text, i) => {
      const n = i + 1;
      const options = values.map((v) => h('label', { className: 'sq-option' },
        h('input', { type: 'radio', name: `sus-${n}`, value: String(v), id: `sus-${n}-${v}` }),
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
}

// ------------------------------------------------------------ NASA-TLX

class TlxForm {
  constructor(spec) {
    this.spec = spec;       // {subscales: [{key, label, description, low, high}], min, max, step, pairs: [{key, first, second}]}
    this.ratings = {};      // key -> value, only once the slider was set
    this.sliders = {};
    this.choices = {};      // pair key -> winner
    this.pairRows = [];
  }

  label(key) {
    const s = this.spec.subscales.find((x) => x.key === key);
    return s ? s.label : key;
  }

  render() {
    const { subscales, min, max, step, pairs } = this.spec;
    const ratingList = h('ol', { className: 'sq-tlx-ratings' });
    for (const s of subscales) {
      const output = h('output', { className: 'sq-value', id: `tlx-${s.key}-value` }, 'not rated');
      const slider = h('input', { type: 'range', min, max, step, value: String((min + max) / 2), id: `tlx-${s.key}`,
        className: 'sq-slider unset', 'aria-describedby': `tlx-${s.key}-desc`, 'aria-valuetext': 'not rated' });
      const set = () => {
        this.ratings[s.key] = Number(slider.value);
        slider.classList.remove('unset');
        output.textContent = slider.value;
        slider.setAttribute('aria-valuetext', slider.value);
        row.classList.remove('sq-missing');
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
      this.sliders[s.key] = { slider, row };
      ratingList.append(row);
    }
    const pairList = h('ol', { className: 'sq-pairs' });
    pairs.forEach((pair, i) => {
      const buttons = [pair.first, pair.second].map((key) => h('button', { type: 'button', className: 'sq-pick',
        'aria-pressed': 'false', dataset: { pick: key }, onclick: () => this.pick(pair, key, row) }, this.label(key)));
      const row = h('li', { className: 'sq-item sq-pair', dataset: { pair: pair.key } },
        h('span', { className: 'sq-pair-num' }, `${i + 1} / ${pairs.length}`),
        h('div', { className: 'sq-pair-buttons', role: 'group', 'aria-label': `Comparison ${i + 1}: ${this.label(pair.first)} or ${this.label(pair.second)}` },
          buttons[0], h('span', { className: 'sq-or', 'aria-hidden': 'true' }, 'or'), buttons[1]));
      this.pairRows.push({ pair, row });
      pairList.append(row);
    });
    return h('div', {},
      h('h2', { className: 'sq-part' }, 'Part 1 · Ratings'),
      h('p', { className: 'sx-hint' }, `Move each slider to the point that matches the task (${min} to ${max}, in steps of ${step}). ` +
        'A slider counts once it has been touched.'),
      ratingList,
      h('h2', { className: 'sq-part' }, 'Part 2 · Which contributed more to the workload?'),
      h('p', { className: 'sx-hint' }, 'For each pair, tap the one that was the more important source of workload in this task.'),
      pairList);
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

  answers() {
    return { ratings: { ...this.ratings }, pairs: { ...this.choices } };
  }
}
