// Training page, template sets: building a set from the open recording, its quality
// report (each method beside the original, confusion matrices as SVG), activating it, and
// which set the rig uses. Methods of TrainingPage (training.js mixes them in), so `this`
// is the page.

import { api, rigPath, download } from './api.js';
import { busy, esc } from './dom.js';
import { num, percent, plural, secs } from './format.js';

export const METHODS = {
  paper: 'original (one template per gesture)',
  verified: 'verified (clustered templates + DTW check)',
  segmented: 'segmented (motion segments, each named once)',
};

export const templateSets = {
  async buildSet() {
    if (!this.recording) return;
    const rec = this.recording;
    this.showError(this.el.viewError, null);
    if (this.dirty.size) {
      this.showError(this.el.viewError, new Error('Save the epoch changes first: the set is built from the saved epochs.'));
      return;
    }
    await busy(this.el.build, async () => {
      try {
        const set = await api('/api/template-sets', {
          method: 'POST',
          body: { recordings: [rec.id], participant: rec.participant ?? null, hand: rec.hand || 'right',
            method: this.el.method.value || 'paper' } });
        if (!this.alive) return;
        this.set = set;
        this.renderReport();
        if (set.method === 'segmented') this.loadCuts();
      } catch (err) {
        this.showError(this.el.viewError, err);
      }
    });
  },

  renderReport() {
    const set = this.set;
    const r = set.report || {};
    this.el.reportCard.hidden = false;
    this.showError(this.el.reportError, null);
    this.el.reportCard.dataset.method = set.method || 'paper';
    this.el.setState.textContent = `set #${set.id} · ${set.method || 'paper'} method · ${set.participant || 'shared'} · ${set.hand} · ${set.active ? 'active' : 'not active'}`;
    // Every method the report has figures for, the original (the baseline) first.
    const methods = r.methods || { [set.method || 'paper']: r };
    const order = Object.keys(methods).sort((a, b) => (a === 'paper' ? -1 : b === 'paper' ? 1 : 0));
    const own = methods[set.method] || methods[order[0]];
    const acc = percent(own.loo_accuracy, 1);
    const columns = order.map((m) => this.methodColumn(m, methods[m], m === set.method)).join('');
    const gestures = Object.entries(r.gestures || {}).map(([name, info]) => {
      const W = 300;
      const H = 38;
      const X = (v) => 8 + Math.max(0, Math.min(1, v)) * (W - 16);
      const dots = (info.own_scores || []).map((s, i) =>
        `<circle cx="${X(s).toFixed(1)}" cy="${(16 + ((i % 3) - 1) * 5).toFixed(1)}" r="3.5" fill="${s < info.threshold ? '#f87171' : '#4ade80'}"><title>${s}</title></circle>`).join('');
      const thr = `<line x1="${X(info.threshold)}" x2="${X(info.threshold)}" y1="2" y2="28" stroke="#facc15" stroke-width="2"/>`;
      const p99 = info.null_p99 == null ? ''
        : `<line x1="${X(info.null_p99)}" x2="${X(info.null_p99)}" y1="4" y2="28" stroke="#94a3b8" stroke-width="1.5" stroke-dasharray="3 2"/>`;
      const axis = `<line x1="8" x2="${W - 8}" y1="28" y2="28" stroke="#475569"/>` +
        [0, 0.5, 1].map((v) => `<text x="${X(v)}" y="37" font-size="9" fill="#94a3b8" text-anchor="middle">${v}</text>`).join('');
      const v = (r.verified || {})[name];
      const verified = v ? `<div class="fine tr-verified-line">verified: ${esc(plural((v.clusters || []).length, 'template'))}
          · DTW limit ${num(Number(v.limit), 3)}${v.own_beyond_limit ? ` · <span class="tr-warn">${esc(v.own_beyond_limit)} beyond</span>` : ''}
          ${v.wait_s ? ` · waits ${secs(Number(v.wait_s), 2)}` : ''}</div>` : '';
      return `<div class="tr-gesture" data-gesture="${esc(name)}">
        <div><b>${esc(name)}</b> <span class="fine">${esc(info.epochs)} epochs · threshold
          <b class="tr-thr">${num(Number(info.threshold), 3)}</b>${info.null_p99 == null ? '' : ` · null p99 ${num(Number(info.null_p99), 3)}`}
          ${info.own_below_threshold ? ` · <span class="tr-warn">${esc(info.own_below_threshold)} below</span>` : ''}</span></div>
        <svg width="${W}" height="${H}" viewBox="0 0 ${W} ${H}" role="img" aria-label="${esc(name)} correlations">${axis}${p99}${thr}${dots}</svg>
        ${verified}
      </div>`;
    }).join('');
    this.el.report.innerHTML = `
      <p class="tr-acc">Leave-one-out accuracy (${esc(set.method || 'paper')}): <b id="tr-accuracy">${acc}</b></p>
      <div class="tr-methods">${columns}</div>
      <p class="fine" data-role="report-cuts" hidden></p>
      <div><h3>Correlation with the original template <span class="fine">(yellow: threshold, grey dashed: null p99)</span></h3>${gestures}</div>`;
    this.el.use.textContent = `Use for rig (${set.participant || 'shared'})`;
    this.renderReportCuts();
  },

  methodColumn(method, m, own) {
    const labels = m.labels || [];
    const conf = m.confusion || [];
    const rejected = m.rejected || [];
    const anyRejected = rejected.some((n) => n > 0);
    const max = Math.max(1, ...conf.flat());
    const acc = percent(m.loo_accuracy, 1);
    const cols = labels.length + (anyRejected ? 1 : 0);
    let grid = `<div class="tr-conf" style="grid-template-columns: auto repeat(${cols}, 44px)">` +
      '<span class="tr-conf-corner">true \\ got</span>' +
      labels.map((l) => `<span class="tr-conf-head">${esc(l)}</span>`).join('') +
      (anyRejected ? '<span class="tr-conf-head" title="rejected by the verification">none</span>' : '');
    labels.forEach((l, i) => {
      grid += `<span class="tr-conf-row">${esc(l)}</span>`;
      labels.forEach((_, j) => {
        const n = (conf[i] && conf[i][j]) || 0;
        const a = n ? 0.15 + 0.85 * (n / max) : 0;
        const hue = i === j ? '34,197,94' : '248,113,113';
        grid += `<span class="tr-conf-cell" style="background: rgba(${hue},${a.toFixed(2)})" title="${esc(l)} → ${esc(labels[j])}: ${n}">${n}</span>`;
      });
      if (anyRejected) grid += `<span class="tr-conf-rejected" title="${esc(l)} rejected: ${rejected[i] || 0}">${rejected[i] || 0}</span>`;
    });
    grid += '</div>';
    const rp = m.replay;
    const replay = rp ? `<p class="fine tr-replay" data-role="replay">On the recording: found ${esc(rp.found)} of ${esc(rp.gestures)}
        (recall ${percent(rp.recall)}), precision ${percent(rp.precision)}, ${esc(rp.false)} false
        ${rp.false_per_10_min == null ? '' : `(${esc(rp.false_per_10_min)} per 10 min of non-gesture motion)`}</p>` : '';
    // Per gesture: which one goes unfound (under 80 %, marked) or is declared for nothing.
    const counts = (rp && rp.per_gesture) || {};
    const order = labels.filter((l) => Object.prototype.hasOwnProperty.call(counts, l))
      .concat(Object.keys(counts).filter((g) => !labels.includes(g)));
    const perGesture = order.length ? `<p class="fine tr-replay" data-role="replay-per-gesture">Found per gesture: ${order.map((g) => {
      const c = counts[g];
      const weak = c.epochs > 0 && c.found < 0.8 * c.epochs;
      return `<span data-gesture="${esc(g)}"${weak ? ' class="tr-warn"' : ''}>${esc(g)} ${esc(c.found)}/${esc(c.epochs)}${c.false ? ` (${esc(c.false)} false)` : ''}</span>`;
    }).join(' · ')}</p>` : '';
    return `<section class="tr-method-col${own ? ' own' : ''}" data-method="${esc(method)}">
      <h3>${esc(METHODS[method] || method)}${method === 'paper' ? ' <span class="fine">baseline</span>' : ''}</h3>
      <p class="tr-method-acc">Leave-one-out${method === 'verified' ? ' <span class="fine" title="each epoch left out: named by the DTW check against the other epochs and by the second opinion fitted without it; the limits and clusters are from every epoch">(DTW check + second opinion)</span>' : ''}: <b data-role="method-accuracy">${acc}</b></p>
      ${grid}
      ${replay}
      ${perGesture}
      <button type="button" class="quiet tr-svg" data-svg-method="${esc(method)}">Download confusion (SVG)</button>
    </section>`;
  },

  async downloadConfusion(method, button) {
    if (!this.set) return;
    const id = this.set.id;
    this.showError(this.el.reportError, null);
    await busy(button, async () => {
      try {
        await download(`/api/template-sets/${id}/confusion.svg?method=${encodeURIComponent(method)}`,
          `template-set-${id}-${method}-confusion.svg`);
      } catch (err) {
        this.showError(this.el.reportError, err);
      }
    });
  },

  async activateSet() {
    if (!this.set) return;
    this.showError(this.el.reportError, null);
    await busy(this.el.activate, async () => {
      try {
        const set = await api(`/api/template-sets/${this.set.id}/activate`, { method: 'POST' });
        if (!this.alive) return;
        this.set = { ...this.set, ...set };
        this.renderReport();
        this.ctx.notify(`Template set ${set.id} is active for ${set.participant || 'shared'}.`);
        this.loadSource();
      } catch (err) {
        this.showError(this.el.reportError, err);
      }
    });
  },

  async useForRig() {
    const participant = this.set ? (this.set.participant ?? null)
      : (this.recording ? this.recording.participant ?? null : null);
    this.showError(this.el.reportError, null);
    await busy(this.el.use, async () => {
      try {
        const state = await api(rigPath(this.rig, '/participant'), { method: 'PUT', body: { participant } });
        if (!this.alive) return;
        this.showSource(state);
      } catch (err) {
        this.showError(this.el.reportError, err);
      }
    });
  },

  async loadSource() {
    try {
      const state = await api(rigPath(this.rig));
      if (this.alive) this.showSource(state);
    } catch (err) {
      if (this.alive) this.el.source.textContent = err.message;
    }
  },

  showSource(state) {
    const t = (state && (state.templates || (state.state && state.state.templates))) || null;
    if (!t) { this.el.source.textContent = '—'; return; }
    this.el.source.dataset.source = t.source || '';
    this.el.source.textContent = `${t.source || '—'}` + (t.participant ? ` · participant ${t.participant}` : ' · no participant');
    // A set the server could not use was passed over: say which and why.
    const problems = t.problems || [];
    this.el.sourceProblems.textContent = problems.join(' ');
    this.el.sourceProblems.hidden = problems.length === 0;
  },
};
