// Training page, one recording's epochs: opening a recording, its epoch list (accept,
// reject, save), CSV export, and the segmenter's cuts on it (the summary line, each
// missed epoch's why, and the line in the set's report). Methods of TrainingPage
// (training.js mixes them in), so `this` is the page.

import { api, download } from './api.js';
import { busy, esc, fill, h } from './dom.js';
import { plural, secsSpan } from './format.js';

const WHY = {
  none: 'no segment (its motion stayed under the thresholds, or was too short or too long)',
  late: 'its segment starts too late',
  merged: "one segment with an earlier epoch's",
};

export const epochReview = {
  async open(id) {
    this.showError(this.el.viewError, null);
    let rec;
    try {
      rec = await api(`/api/recordings/${encodeURIComponent(id)}`);
    } catch (err) {
      this.ctx.notify(`Recording ${id}: ${err.message}`, 'error');
      return;
    }
    if (!this.alive) return;
    this.recording = rec;
    this.epochs = (rec.epochs || []).map((e) => ({ ...e }));
    this.dirty.clear();
    for (const li of this.el.list.querySelectorAll('[data-id]')) li.classList.toggle('active', Number(li.dataset.id) === rec.id);
    this.el.view.hidden = false;
    this.el.view.dataset.recording = rec.id;
    this.el.viewTitle.textContent = `Recording #${rec.id} · ${rec.participant || 'shared'} · ${rec.hand} hand · ` +
      `${(rec.gestures || []).join(', ')} · ${rec.status} · ${(rec.data || []).length} samples`;
    this.cuts = null;
    this.renderEpochs();
    this.draw();
    this.loadCuts();
  },

  // The segmenter's cuts: a segmented set's thresholds when the last set built is one
  // made from this recording, else thresholds fitted from the recording's saved epochs.
  async loadCuts() {
    const rec = this.recording;
    if (!rec) return;
    const set = this.set && this.set.method === 'segmented' &&
      (this.set.recordings || []).includes(rec.id) ? this.set.id : null;
    const query = set == null ? '' : `?set=${encodeURIComponent(set)}`;
    let cuts = null;
    let error = null;
    try {
      cuts = await api(`/api/recordings/${encodeURIComponent(rec.id)}/segments${query}`);
    } catch (err) {
      error = err;
    }
    if (!this.alive || this.recording !== rec) return;
    this.cuts = cuts;
    this.cutsError = error;
    this.renderCutsSummary();
    this.renderEpochs();
    this.draw();
  },

  renderCutsSummary() {
    const line = this.el.cutsLine;
    const c = this.cuts;
    line.dataset.found = c ? c.found : '';
    line.dataset.labelled = c ? c.labelled : '';
    if (!c) {
      line.textContent = this.cutsError ? `Segmenter: ${this.cutsError.message}` : '';
      this.renderReportCuts();
      return;
    }
    const missed = c.epochs.filter((e) => e.segment == null);
    line.innerHTML = `Segmenter (${esc(c.source)}): <b data-role="cuts-count">${esc(c.found)} segments found / ${esc(c.labelled)} epochs labelled</b>` +
      ` · ${esc(plural(c.matched, 'epoch'))} with a segment of ${esc(c.labelled)}` +
      (missed.length ? ` · <span class="tr-warn">unfound: ${missed.map((e) => `${esc(e.index + 1)}. ${esc(e.gesture)}`).join(', ')}</span>` : '') +
      ' <span class="fine">(dashed bands on the plot)</span>';
    this.renderReportCuts();
  },

  // In the set's report too: the cuts on its recording (the one open, when it is one).
  renderReportCuts() {
    const node = this.el.report.querySelector('[data-role="report-cuts"]');
    if (!node) return;
    const c = this.cuts;
    const ours = c && this.set && (this.set.recordings || []).includes(c.recording);
    node.hidden = !ours;
    node.textContent = ours ? `Segmenter cuts on recording #${c.recording} (${c.source}): ` +
      `${c.found} segments found / ${c.labelled} epochs labelled, ${c.matched} epochs with their segment` : '';
  },

  setStatus(id, status, render = true) {
    const ep = this.epochs.find((e) => e.id === id);
    if (!ep || ep.status === status) return;
    ep.status = status;
    this.dirty.add(id);
    if (render) { this.renderEpochs(); this.draw(); }
  },

  renderEpochs() {
    const list = this.el.epochs;
    fill(list, this.epochs.length ? null : h('li', { className: 'fine' }, 'No epochs.'));
    for (const ep of this.epochs) {
      const li = h('li', { className: 'tr-epoch', dataset: { status: ep.status, epoch: ep.id } });
      li.innerHTML = `<span class="tr-swatch"></span>
        <b>${esc(ep.index + 1)}. ${esc(ep.gesture)}</b>
        <span class="tr-times">${secsSpan(ep.start_ms - this.t0(), ep.end_ms - this.t0())}</span>
        <span class="tr-status" data-status="${esc(ep.status)}">${esc(ep.status)}${this.dirty.has(ep.id) ? ' *' : ''}</span>
        ${ep.found === false ? '<span class="fine">no motion found</span>' : ''}
        ${this.cutWhy(ep)}
        <span class="spacer"></span>
        <button type="button" class="tr-accept" data-epoch-id="${esc(ep.id)}" aria-pressed="${ep.status === 'accepted'}">Accept</button>
        <button type="button" class="tr-reject" data-epoch-id="${esc(ep.id)}" aria-pressed="${ep.status === 'rejected'}">Reject</button>`;
      list.append(li);
    }
    this.el.dirty.textContent = this.dirty.size ? plural(this.dirty.size, 'unsaved change') : '';
  },

  cutWhy(ep) {
    const cut = this.cuts && this.cuts.epochs.find((e) => e.id === ep.id);
    if (!cut || cut.segment != null) return '';
    return `<span class="tr-warn tr-cut-why" data-why="${esc(cut.why)}">segmenter: ${esc(WHY[cut.why] || cut.why)}</span>`;
  },

  async saveEpochs() {
    if (!this.recording) return;
    const id = this.recording.id;
    const changed = this.epochs.filter((e) => this.dirty.has(e.id))
      .map((e) => ({ id: e.id, start_ms: e.start_ms, end_ms: e.end_ms, status: e.status }));
    this.showError(this.el.viewError, null);
    await busy(this.el.save, async () => {
      try {
        const rec = await api(`/api/recordings/${id}/epochs`, { method: 'PUT', body: { epochs: changed } });
        if (!this.alive || !this.recording || this.recording.id !== id) return;
        this.recording = { ...this.recording, ...rec, data: this.recording.data, columns: this.recording.columns };
        this.epochs = (rec.epochs || []).map((e) => ({ ...e }));
        this.dirty.clear();
        this.renderEpochs();
        this.draw();
        this.el.dirty.textContent = 'saved';
        this.loadList();
        this.loadCuts();
      } catch (err) {
        this.showError(this.el.viewError, err);
      }
    });
  },

  async exportCsv() {
    if (!this.recording) return;
    const id = this.recording.id;
    this.showError(this.el.viewError, null);
    try {
      await download(`/api/recordings/${id}/export`, `recording-${id}.csv`);
    } catch (err) {
      this.showError(this.el.viewError, err);
    }
  },
};
