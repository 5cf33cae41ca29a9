// Training page, recording panel: starting and stopping a prompted recording on the rig,
// following its progress, the recordings list and CSV import. Methods of TrainingPage
// (training.js mixes them in), so `this` is the page.

import { api, rigPath, postText } from './api.js';
import { busy, esc, fill, h, q } from './dom.js';
import { stamp } from './format.js';

export const GESTURES = ['up', 'down', 'left', 'right', 'circle'];
const POLL_MS = 500;

export const recordingPanel = {
  async startRecording() {
    const gestures = GESTURES.filter((g) => q(`#tr-g-${g}`, this.root).checked);
    const repetitions = Number(this.el.reps.value);
    const period = Number(this.el.period.value);
    if (!gestures.length) { this.showError(this.el.startError, new Error('Choose at least one gesture.')); return; }
    if (!Number.isInteger(repetitions) || repetitions < 1 || repetitions > 60) {
      this.showError(this.el.startError, new Error('Repetitions: a whole number from 1 to 60.')); return;
    }
    if (!Number.isFinite(period)) { this.showError(this.el.startError, new Error('Period: a number of seconds.')); return; }
    const participant = this.el.participant.value.trim() || null;
    this.showError(this.el.startError, null);
    await busy(this.el.start, async () => {
      try {
        const progress = await api(rigPath(this.rig, '/recording'), {
          method: 'POST', body: { participant, gestures, repetitions, period_s: period } });
        this.showProgress(progress);
        this.schedulePoll();
      } catch (err) {
        this.showError(this.el.startError, err);
      }
    });
  },

  async stopRecording() {
    await busy(this.el.stop, async () => {
      try {
        await api(rigPath(this.rig, '/recording'), { method: 'DELETE' });
        if (this.running) this.running.stopped = true;
      } catch (err) {
        if (err.status !== 404) this.showError(this.el.startError, err);
      }
      this.poll();
    });
  },

  schedulePoll() {
    clearTimeout(this.pollTimer);
    if (this.alive) this.pollTimer = setTimeout(() => this.poll(), POLL_MS);
  },

  async poll() {
    clearTimeout(this.pollTimer);
    let progress;
    try {
      // {"running": false} while none runs; else the recording's progress.
      progress = await api(rigPath(this.rig, '/recording'));
    } catch (err) {
      this.showError(this.el.startError, err);
      if (this.running) this.schedulePoll();
      return;
    }
    if (!this.alive) return;
    if (progress && progress.running) {
      this.showProgress(progress);
      this.schedulePoll();
      return;
    }
    const finished = this.running;
    this.running = null;
    this.el.stop.hidden = true;
    this.el.start.hidden = false;
    if (finished) {
      const state = (progress && progress.recording === finished.recording && progress.state)
        || (finished.stopped ? 'stopped early' : 'finished');
      this.el.progress.textContent = `recording ${finished.recording}: ${state}, ${finished.done} / ${finished.total} prompts`;
      await this.loadList();
      if (finished.recording != null) this.open(finished.recording);
    }
  },

  showProgress(p) {
    this.running = p;
    this.el.start.hidden = true;
    this.el.stop.hidden = false;
    const who = p.participant ? `participant ${p.participant}` : 'shared';
    this.el.progress.textContent = `${p.done} / ${p.total}` +
      (p.gesture ? `, now: ${p.gesture}` : ', starting…') + ` · ${who}`;
  },


  async loadList() {
    let data;
    try {
      data = await api('/api/recordings');
    } catch (err) {
      if (!this.alive) return;
      fill(this.el.list, h('li', { className: 'tr-error' }, err.message));
      return;
    }
    if (!this.alive) return;
    const rows = (data && data.recordings) || [];
    fill(this.el.list, rows.length ? null : h('li', { className: 'fine' }, 'No recordings yet.'));
    for (const r of rows) {
      const active = this.recording && this.recording.id === r.id;
      const li = h('li', { className: active ? 'tr-rec active' : 'tr-rec', dataset: { id: r.id }, tabindex: 0, role: 'button' });
      li.innerHTML = `<b>#${esc(r.id)}</b> <span>${esc(r.participant || 'shared')}</span>
        <span class="fine">${esc((r.gestures || []).join(', '))}</span>
        <span class="tr-status" data-status="${esc(r.status)}">${esc(r.status)}</span>
        <span class="fine">${esc(r.epochs)} epochs · ${esc(stamp(r.created_at))}</span>`;
      this.el.list.append(li);
    }
  },

  async importCsv() {
    const file = this.el.importFile.files && this.el.importFile.files[0];
    if (!file) return;
    const participant = this.el.participant.value.trim();
    const query = participant ? `?participant=${encodeURIComponent(participant)}` : '';
    try {
      const data = await postText(`/api/recordings/import${query}`, await file.text());
      const epochs = Array.isArray(data.epochs) ? data.epochs.length : data.epochs;
      this.ctx.notify(`Imported recording ${data.id} (${epochs} epochs).`);
      await this.loadList();
      this.open(data.id);
    } catch (err) {
      this.ctx.notify(`Import failed: ${err.message}`, 'error');
    } finally {
      this.el.importFile.value = '';
    }
  },
};
