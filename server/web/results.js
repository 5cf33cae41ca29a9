// WristPilot console, study: the results of a study (#/study/{id}/results), as the
// paper reports them. Per course: the per-participant table (travel, pins and total for
// each interface, and the Mean row), the paired comparison of the first two interfaces
// (mean difference with its 95 % CI, paired t, Wilcoxon, d_z, rank-biserial r, relative
// reduction, share of faster trials), a paired-lines plot and box plots; overall, the
// share of faster trials; the SUS and NASA-TLX scores per interface. Downloads from the
// server: the long CSV (every trial, both clocks), the wide CSV (these tables, rounded),
// the questionnaire items (every SUS and TLX answer), the audit trail and the codebook
// (every exported column described); and the report as JSON.

import { api, download } from './api.js';
import { h, fill, saveBlob, busy } from './dom.js';
import { title, num, secs, signed, percent, pValue, plural } from './format.js';
import { crumbs, paths } from './study_util.js';
import { pairedPlot, boxPlot, SERIES_COLOURS } from './plots.js';

const INSTRUMENTS = [
  { key: 'sus', label: 'SUS', unit: 'SUS score', domain: [0, 100], hint: '0..100, higher is more usable (68 is about average)' },
  { key: 'tlx_raw', label: 'NASA-TLX (raw)', unit: 'TLX', domain: [0, 100], hint: 'mean of the six ratings, higher is more workload' },
  { key: 'tlx_weighted', label: 'NASA-TLX (weighted)', unit: 'TLX', domain: [0, 100], hint: 'ratings weighted by the pairwise tallies' },
];

const safeName = (name) => String(name).replace(/[^A-Za-z0-9._-]+/g, '_');

export class ResultsView {
  constructor(ctx) {
    this.ctx = ctx;
    this.studyId = ctx.route.studyId;
    this.alive = false;
    this.report = null;
  }

  mount(root) {
    this.alive = true;
    this.root = root;
    fill(root, crumbs([{ label: 'Studies', href: paths.studies() }, { label: '…' }]), h('p', { className: 'fine' }, 'loading…'));
    this.load();
  }

  unmount() { this.alive = false; }

  async load() {
    let study, report;
    try {
      [study, report] = await Promise.all([
        api(`/api/study/studies/${this.studyId}`),
        api(`/api/study/studies/${this.studyId}/report`),
      ]);
    } catch (err) {
      if (!this.alive) return;
      fill(this.root, crumbs([{ label: 'Studies', href: paths.studies() }, { label: 'Results' }]),
        h('p', { className: 'sx-error' }, err.status === 404 ? `Study ${this.studyId} does not exist.` : `Could not load the results: ${err.message}`));
      this.ctx.fail('', err);
      return;
    }
    if (!this.alive) return;
    this.ctx.reached();
    this.study = study;
    this.report = report;
    this.render();
  }

  render() {
    const r = this.report;
    const ifaces = r.interfaces;
    const cmp = r.comparison;
    fill(this.root,
      crumbs([{ label: 'Studies', href: paths.studies() }, { label: this.study.name, href: paths.study(this.study.id) },
        { label: 'Results' }]),
      h('div', { className: 'sx-head' },
        h('div', { className: 'sx-title' }, h('h1', {}, `Results · ${this.study.name}`),
          h('p', { className: 'sx-meta' }, cmp
            ? `${title(cmp.a)} (A) compared with ${title(cmp.b)} (B); differences are A − B, so a negative difference means ${title(cmp.a)} was faster.`
            : 'One interface only: nothing to compare.')),
        this.downloads()),
      this.overall(),
      ...r.course_names.map((course) => this.course(course, r.courses[course], ifaces, cmp)),
      this.questionnaires(ifaces, cmp));
  }

  downloads() {
    const identities = h('input', { type: 'checkbox', id: 'rs-identities' });
    const get = (format, button) => busy(button, async () => {
      const query = `format=${format}${format === 'long' ? `&identities=${identities.checked}` : ''}`;
      try {
        await download(`/api/study/studies/${this.studyId}/export?${query}`, `${safeName(this.study.name)}-${format}.csv`);
      } catch (err) { this.ctx.fail(`${format} CSV not downloaded`, err); }
    });
    return h('div', { className: 'rs-downloads', role: 'group', 'aria-label': 'Downloads' },
      h('button', { type: 'button', className: 'quiet', id: 'rs-long', onclick: (e) => get('long', e.currentTarget) }, 'Long CSV'),
      h('button', { type: 'button', className: 'quiet', id: 'rs-wide', onclick: (e) => get('wide', e.currentTarget) }, 'Wide CSV'),
      h('button', { type: 'button', className: 'quiet', id: 'rs-items', title: 'every SUS and NASA-TLX answer, one row per form',
        onclick: (e) => get('items', e.currentTarget) }, 'Questionnaire items CSV'),
      h('button', { type: 'button', className: 'quiet', id: 'rs-audit', title: 'every change to the study’s data: who, when, before and after',
        onclick: (e) => get('audit', e.currentTarget) }, 'Audit CSV'),
      h('button', { type: 'button', className: 'quiet', id: 'rs-codebook', title: 'every column of every export: meaning, unit, allowed values',
        onclick: (e) => get('codebook', e.currentTarget) }, 'Codebook CSV'),
      h('button', { type: 'button', className: 'quiet', id: 'rs-json', onclick: () => saveBlob(
        new Blob([JSON.stringify(this.report, null, 2)], { type: 'application/json' }), `${safeName(this.study.name)}-report.json`) },
      'Report JSON'),
      h('label', { className: 'sx-check small' }, identities, h('span', {}, 'names and contacts in the long CSV')));
  }

  overall() {
    const o = this.report.overall;
    const cmp = this.report.comparison;
    if (!cmp) return null;
    const share = (name) => `${title(name)} faster in ${percent(o.share_faster[name])} (${o.faster_count[name] ?? 0} of ${o.n_pairs})`;
    return h('section', { className: 'card sx-card rs-overall', id: 'rs-overall' },
      h('h2', {}, 'Overall'),
      o.n_pairs
        ? h('p', { className: 'rs-big' }, `${share(cmp.a)} · ${share(cmp.b)} of the paired trials`,
          h('span', { className: 'fine' }, ` (${o.n_pairs - (o.faster_count[cmp.a] ?? 0) - (o.faster_count[cmp.b] ?? 0)} ties)`))
        : h('p', { className: 'fine' }, 'No paired trials yet: a participant needs a counted trial with both interfaces on a course.'));
  }

  course(course, c, ifaces, cmp) {
    const head1 = h('tr', {}, h('th', { scope: 'col', rowspan: 2 }, 'Participant'),
      ifaces.map((iface, i) => h('th', { scope: 'colgroup', colspan: 3, className: 'rs-iface', style: `color: ${SERIES_COLOURS[i % SERIES_COLOURS.length]}` }, title(iface))));
    const head2 = h('tr', {}, ifaces.map(() => ['Travel (s)', 'Pins', 'Total (s)'].map((x) => h('th', { scope: 'col', className: 'num' }, x))));
    const cells = (values) => ifaces.map((iface) => {
      const v = values[iface] || {};
      return [h('td', { className: 'num' }, num(v.travel_time_s, 1)),
        h('td', { className: 'num' }, v.pins == null ? '—' : Number.isInteger(v.pins) ? String(v.pins) : num(v.pins, 1)),
        h('td', { className: 'num rs-total' }, num(v.total_time_s, 1))];
    });
    const rows = c.table.rows.map((row) => h('tr', { dataset: { participant: row.participant } },
      h('th', { scope: 'row' }, row.participant), cells(row.interfaces)));
    const table = h('div', { className: 'sx-table-wrap' }, h('table', { className: 'sx-table rs-table' },
      h('thead', {}, head1, head2),
      h('tbody', {}, rows.length ? rows : h('tr', {}, h('td', { colspan: 1 + 3 * ifaces.length, className: 'fine' }, 'no counted trials yet'))),
      h('tfoot', {}, h('tr', { className: 'rs-mean' }, h('th', { scope: 'row' }, 'Mean'), cells(c.table.mean)))));

    const plots = h('div', { className: 'rs-plots' });
    if (cmp) {
      const pairs = c.table.rows
        .filter((row) => c.pairs.includes(row.participant))
        .map((row) => ({ label: row.participant, a: row.interfaces[cmp.a].total_time_s, b: row.interfaces[cmp.b].total_time_s }));
      plots.append(h('figure', { className: 'rs-figure' }, pairedPlot({ labels: [title(cmp.a), title(cmp.b)], pairs, unit: 's',
        title: `${title(course)}: total time per participant` }), h('figcaption', {}, 'Total time (s) per participant, A vs B')));
    }
    const groups = ifaces.map((iface, i) => ({ label: title(iface), colour: SERIES_COLOURS[i % SERIES_COLOURS.length],
      values: c.table.rows.map((row) => row.interfaces[iface].total_time_s).filter((v) => typeof v === 'number') }));
    plots.append(h('figure', { className: 'rs-figure' }, boxPlot({ groups, unit: 's', title: `${title(course)}: total time by interface` }),
      h('figcaption', {}, 'Total time (s) by interface')));

    const any = c.table.rows.length > 0;
    return h('section', { className: 'card sx-card rs-course', dataset: { course } },
      h('div', { className: 'card-head' }, h('h2', {}, title(course)),
        cmp ? h('span', { className: 'fine' }, plural(c.n_pairs, 'paired participant')) : null),
      table, cmp && any ? this.stats(c, cmp) : null, any ? plots : null);
  }

  stats(c, cmp) {
    const t = c.paired_t || {};
    const w = c.wilcoxon || {};
    const ci = c.ci95 ? `95 % CI [${signed(c.ci95[0], 1)}, ${signed(c.ci95[1], 1)}] s` : '95 % CI —';
    const faster = [cmp.a, cmp.b].map((name) =>
      `${title(name)} ${percent(c.share_faster[name])} (${c.faster_count[name] ?? 0} of ${c.n_pairs})`).join(' · ');
    const item = (label, value, key) => h('div', { dataset: { stat: key } }, h('dt', {}, label), h('dd', {}, value));
    return h('div', { className: 'rs-stats' },
      h('dl', {},
        item('Mean difference (A − B)', `${c.mean_difference_s == null ? '—' : `${signed(c.mean_difference_s, 1)} s`} · ${ci}`, 'difference'),
        item('Paired t-test', t.t == null ? '—' : `t(${t.df}) = ${num(t.t, 2)}, p = ${pValue(t.p)}`, 'paired_t'),
        item('Wilcoxon signed-rank', w.p == null ? '—' : `W = ${num(w.statistic, 1)}, p = ${pValue(w.p)}`, 'wilcoxon'),
        item('Cohen’s d_z', num(c.cohen_dz, 2), 'cohen_dz'),
        item('Rank-biserial r', num(c.rank_biserial, 2), 'rank_biserial'),
        item(`Reduction (1 − mean A / mean B)`, c.reduction == null ? '—'
          : `${percent(c.reduction, 1)} (means of the pairs: ${secs(c.paired_mean_total_s[cmp.a], 1)} vs ${secs(c.paired_mean_total_s[cmp.b], 1)})`, 'reduction'),
        item('Faster', c.n_pairs ? faster : '—', 'share_faster')),
      c.note ? h('p', { className: 'fine rs-note' }, c.note) : null);
  }

  questionnaires(ifaces, cmp) {
    const q = this.report.questionnaires || {};
    const blocks = INSTRUMENTS.filter((ins) => q[ins.key] && ifaces.some((i) => (q[ins.key].interfaces[i] || {}).n)).map((ins) => {
      const data = q[ins.key];
      const rows = ifaces.map((iface) => {
        const d = data.interfaces[iface] || {};
        return h('tr', {}, h('th', { scope: 'row' }, title(iface)), h('td', { className: 'num' }, String(d.n ?? 0)),
          h('td', { className: 'num' }, num(d.mean, 1)), h('td', { className: 'num' }, num(d.sd, 1)), h('td', { className: 'num' }, num(d.median, 1)));
      });
      const p = data.paired || {};
      const paired = cmp && p.n_pairs
        ? `${p.n_pairs} pairs · mean difference (A − B) ${signed(p.mean_difference, 1)}` +
          (p.t != null ? ` · t(${p.df}) = ${num(p.t, 2)}, p = ${pValue(p.t_p)}` : '') +
          (p.wilcoxon_p != null ? ` · Wilcoxon p = ${pValue(p.wilcoxon_p)}` : '')
        : 'no participant answered for both interfaces yet';
      const groups = ifaces.map((iface, i) => ({ label: title(iface), colour: SERIES_COLOURS[i % SERIES_COLOURS.length],
        values: Object.values((data.interfaces[iface] || {}).scores || {}) }));
      return h('div', { className: 'rs-q', dataset: { instrument: ins.key } },
        h('h3', {}, ins.label, h('span', { className: 'fine' }, ` · ${ins.hint}`)),
        h('div', { className: 'rs-q-body' },
          h('div', {},
            h('table', { className: 'sx-table rs-q-table' },
              h('thead', {}, h('tr', {}, ['Interface', 'n', 'Mean', 'SD', 'Median'].map((x) => h('th', { scope: 'col' }, x)))),
              h('tbody', {}, rows)),
            h('p', { className: 'fine' }, paired, p.note ? ` (${p.note})` : '')),
          h('figure', { className: 'rs-figure' }, boxPlot({ groups, unit: ins.unit, domain: ins.domain, title: `${ins.label} by interface` }),
            h('figcaption', {}, `${ins.label} by interface`))));
    });
    return h('section', { className: 'card sx-card rs-questionnaires', id: 'rs-questionnaires' },
      h('h2', {}, 'Questionnaires'),
      blocks.length ? blocks : h('p', { className: 'fine' }, 'No questionnaire answered yet.'));
  }
}
