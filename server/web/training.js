// WristPilot console, "Training" page: prompted gesture recordings on a rig, the
// recordings list, one recording's stream with its epochs (drag the boundaries, accept,
// reject, save), CSV export / import, and building a template set with its quality
// report, activating it and choosing whose set the rig uses. A set is built with the
// original method ("paper"), the verified or the segmented one; the report shows each
// method beside the original, and each method's confusion matrix downloads as SVG. The
// motion segmenter's cuts are drawn as bands over the open recording's plot, with the
// count of segments found against epochs labelled and, per epoch it missed, why (the
// thresholds fitted from the recording, or a segmented set's own once one is built).
// Page interface (see console.js): new TrainingPage(ctx), mount(el), unmount().

import { api, rigPath } from './api.js';
import { download, postText } from './study_util.js';

const GESTURES = ['up', 'down', 'left', 'right', 'circle'];
const POLL_MS = 500;
const HANDLE_PX = 14;         // how near (css px) a pointer must be to grab a boundary
const MIN_EPOCH_MS = 40;
const CHANNEL_COLOURS = ['#f87171', '#4ade80', '#60a5fa', '#fbbf24', '#c084fc', '#22d3ee'];
const STATUS_COLOURS = {
  proposed: [250, 204, 21], accepted: [34, 197, 94], rejected: [148, 163, 184],
};
const PAD = { left: 52, right: 12, top: 34, bottom: 26, gap: 14 };
const METHODS = {
  paper: 'original (one template per gesture)',
  verified: 'verified (clustered templates + DTW check)',
  segmented: 'segmented (motion segments, each named once)',
};
const CUT_COLOURS = { matched: '56,189,248', unmatched: '248,113,113' };
const WHY = {
  none: 'no segment (its motion stayed under the thresholds, or was too short or too long)',
  late: 'its segment starts too late',
  merged: "one segment with an earlier epoch's",
};

const esc = (s) => String(s ?? '').replace(/[&<>"']/g, (c) => ({
  '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
const secs = (ms) => (ms / 1000).toFixed(2);

const TEMPLATE = `
  <div class="training">
    <div class="tr-top">
      <section class="card tr-start-card">
        <h2>Start a recording</h2>
        <div class="tr-form">
          <label class="tr-field">Participant
            <input id="tr-participant" type="text" maxlength="64" placeholder="empty = shared"
                   autocapitalize="characters" spellcheck="false"></label>
          <fieldset class="tr-gestures"><legend>Gestures</legend>
            ${GESTURES.map((g) => `<label class="tr-check"><input type="checkbox" id="tr-g-${g}"
              value="${g}"${g === 'circle' ? ' checked' : ''}> ${g}</label>`).join('')}
          </fieldset>
          <label class="tr-field tr-small">Repetitions
            <input id="tr-reps" type="number" min="1" max="60" step="1" value="20" inputmode="numeric"></label>
          <label class="tr-field tr-small">Period (s)
            <input id="tr-period" type="number" min="1.5" max="6" step="0.1" value="2.5" inputmode="decimal"></label>
        </div>
        <div class="tr-row">
          <button id="tr-start" type="button" class="primary">Start recording</button>
          <button id="tr-stop" type="button" class="tr-danger" hidden>Stop</button>
          <span id="tr-progress" class="tr-progress" role="status"></span>
        </div>
        <p class="tr-error" data-role="start-error" role="alert" hidden></p>
      </section>
      <section class="card tr-list-card">
        <div class="card-head"><h2>Recordings</h2>
          <label class="quiet tr-file">Import CSV<input id="tr-import" type="file" accept=".csv,text/csv"></label>
        </div>
        <ul id="tr-recordings" class="tr-recordings"><li class="fine">loading…</li></ul>
      </section>
    </div>

    <section class="card tr-view" data-role="view" hidden>
      <div class="card-head">
        <h2 data-role="view-title">Recording</h2>
        <span class="fine">drag an epoch's edges to adjust it</span>
      </div>
      <div class="tr-plot-wrap" style="position: relative">
        <canvas id="tr-plot" aria-label="Recorded stream with its epochs and the segmenter's cuts"></canvas>
        <div id="tr-cuts" aria-hidden="true" style="position: absolute; left: 0; right: 0; pointer-events: none"></div>
      </div>
      <p class="fine" data-role="cuts" role="status"></p>
      <div class="tr-row">
        <button id="tr-accept-all" type="button" class="quiet">Accept all</button>
        <button id="tr-save" type="button" class="primary">Save epochs</button>
        <span class="fine" data-role="dirty"></span>
        <span class="spacer"></span>
        <button id="tr-export" type="button" class="quiet">Export CSV</button>
        <label class="tr-method">Method
          <select id="tr-method">${Object.entries(METHODS).map(([k, v]) =>
            `<option value="${k}">${v}</option>`).join('')}</select></label>
        <button id="tr-build" type="button" class="primary">Build templates</button>
      </div>
      <p class="tr-error" data-role="view-error" role="alert" hidden></p>
      <ol id="tr-epochs" class="tr-epochs"></ol>
    </section>

    <section class="card" data-role="report-card" hidden>
      <h2>Template set</h2>
      <div id="tr-report" class="tr-report"></div>
      <div class="tr-row">
        <button id="tr-activate" type="button" class="primary">Activate</button>
        <button id="tr-use" type="button" class="quiet">Use for rig</button>
        <span class="fine" data-role="set-state"></span>
      </div>
      <p class="tr-error" data-role="report-error" role="alert" hidden></p>
    </section>

    <section class="card">
      <h2>Rig templates</h2>
      <p>Rig <b data-role="rig"></b> uses: <span id="tr-source">—</span></p>
      <p class="tr-error" id="tr-source-problems" role="alert" hidden></p>
    </section>
  </div>`;

export class TrainingPage {
  constructor(ctx) {
    this.ctx = ctx;
    this.rig = ctx.rig;
    this.root = null;
    this.el = {};
    this.pollTimer = null;
    this.running = null;       // last progress while a recording runs
    this.recording = null;     // the open recording (with data)
    this.epochs = [];          // local, editable copies of its epochs
    this.dirty = new Set();    // ids of changed epochs
    this.drag = null;          // {id, edge, pointerId}
    this.set = null;           // the last built template set
    this.cuts = null;          // the segmenter's cuts on the open recording
    this.cutsError = null;     // why there are none
    this.alive = false;
    this.onResize = () => this.draw();
  }

  mount(el) {
    el.innerHTML = TEMPLATE;
    this.root = el;
    this.alive = true;
    const q = (sel) => el.querySelector(sel);
    this.el = {
      participant: q('#tr-participant'), reps: q('#tr-reps'), period: q('#tr-period'),
      start: q('#tr-start'), stop: q('#tr-stop'), progress: q('#tr-progress'),
      startError: q('[data-role="start-error"]'),
      list: q('#tr-recordings'), importFile: q('#tr-import'),
      view: q('[data-role="view"]'), viewTitle: q('[data-role="view-title"]'),
      plot: q('#tr-plot'), cutBands: q('#tr-cuts'), cutsLine: q('[data-role="cuts"]'),
      epochs: q('#tr-epochs'), acceptAll: q('#tr-accept-all'),
      save: q('#tr-save'), dirty: q('[data-role="dirty"]'), exportBtn: q('#tr-export'),
      build: q('#tr-build'), method: q('#tr-method'), viewError: q('[data-role="view-error"]'),
      reportCard: q('[data-role="report-card"]'), report: q('#tr-report'),
      activate: q('#tr-activate'), use: q('#tr-use'), setState: q('[data-role="set-state"]'),
      reportError: q('[data-role="report-error"]'),
      source: q('#tr-source'), sourceProblems: q('#tr-source-problems'),
      rigName: q('[data-role="rig"]'),
    };
    this.el.rigName.textContent = this.rig;
    this.el.start.addEventListener('click', () => this.startRecording());
    this.el.stop.addEventListener('click', () => this.stopRecording());
    this.el.list.addEventListener('click', (e) => {
      const row = e.target.closest('[data-id]');
      if (row) this.open(Number(row.dataset.id));
    });
    this.el.list.addEventListener('keydown', (e) => {
      const row = e.target.closest('[data-id]');
      if (row && (e.key === 'Enter' || e.key === ' ')) { e.preventDefault(); this.open(Number(row.dataset.id)); }
    });
    this.el.importFile.addEventListener('change', () => this.importCsv());
    this.el.epochs.addEventListener('click', (e) => {
      const btn = e.target.closest('button[data-epoch-id]');
      if (!btn) return;
      this.setStatus(Number(btn.dataset.epochId), btn.classList.contains('tr-accept') ? 'accepted' : 'rejected');
    });
    this.el.acceptAll.addEventListener('click', () => {
      for (const ep of this.epochs) this.setStatus(ep.id, 'accepted', false);
      this.renderEpochs();
      this.draw();
    });
    this.el.save.addEventListener('click', () => this.saveEpochs());
    this.el.exportBtn.addEventListener('click', () => this.exportCsv());
    this.el.build.addEventListener('click', () => this.buildSet());
    this.el.activate.addEventListener('click', () => this.activateSet());
    this.el.use.addEventListener('click', () => this.useForRig());
    this.el.report.addEventListener('click', (e) => {
      const btn = e.target.closest('button[data-svg-method]');
      if (btn) this.downloadConfusion(btn.dataset.svgMethod, btn);
    });
    const p = this.el.plot;
    p.addEventListener('pointerdown', (e) => this.pointerDown(e));
    p.addEventListener('pointermove', (e) => this.pointerMove(e));
    p.addEventListener('pointerup', (e) => this.pointerUp(e));
    p.addEventListener('pointercancel', (e) => this.pointerUp(e));
    window.addEventListener('resize', this.onResize);
    this.ctx.setLive('live');
    this.loadList();
    this.loadSource();
    this.poll();
  }

  unmount() {
    this.alive = false;
    clearTimeout(this.pollTimer);
    window.removeEventListener('resize', this.onResize);
    if (this.root) this.root.innerHTML = '';
    this.root = null;
  }

  // ---------------------------------------------------------- helpers

  showError(node, err) {
    if (!node) return;
    const text = err ? (err.message || String(err)) : '';
    node.textContent = text;
    node.hidden = !text;
    if (err && err.status === 0) this.ctx.setLive('offline');
  }

  async busy(button, fn) {
    if (button) button.disabled = true;
    try { return await fn(); } finally { if (button && this.alive) button.disabled = false; }
  }

  // ---------------------------------------------------------- recording on the rig

  async startRecording() {
    const gestures = GESTURES.filter((g) => this.root.querySelector(`#tr-g-${g}`).checked);
    const repetitions = Number(this.el.reps.value);
    const period = Number(this.el.period.value);
    if (!gestures.length) { this.showError(this.el.startError, new Error('Choose at least one gesture.')); return; }
    if (!Number.isInteger(repetitions) || repetitions < 1 || repetitions > 60) {
      this.showError(this.el.startError, new Error('Repetitions: a whole number from 1 to 60.')); return;
    }
    if (!Number.isFinite(period)) { this.showError(this.el.startError, new Error('Period: a number of seconds.')); return; }
    const participant = this.el.participant.value.trim() || null;
    this.showError(this.el.startError, null);
    await this.busy(this.el.start, async () => {
      try {
        const progress = await api(rigPath(this.rig, '/recording'), {
          method: 'POST', body: { participant, gestures, repetitions, period_s: period } });
        this.showProgress(progress);
        this.schedulePoll();
      } catch (err) {
        this.showError(this.el.startError, err);
      }
    });
  }

  async stopRecording() {
    await this.busy(this.el.stop, async () => {
      try {
        await api(rigPath(this.rig, '/recording'), { method: 'DELETE' });
        if (this.running) this.running.stopped = true;
      } catch (err) {
        if (err.status !== 404) this.showError(this.el.startError, err);
      }
      this.poll();
    });
  }

  schedulePoll() {
    clearTimeout(this.pollTimer);
    if (this.alive) this.pollTimer = setTimeout(() => this.poll(), POLL_MS);
  }

  async poll() {
    clearTimeout(this.pollTimer);
    let progress = null;
    try {
      progress = await api(rigPath(this.rig, '/recording'));
    } catch (err) {
      if (err.status !== 404) { this.showError(this.el.startError, err); if (this.running) this.schedulePoll(); return; }
    }
    if (!this.alive) return;
    if (progress && progress.state === 'running') {
      this.showProgress(progress);
      this.schedulePoll();
      return;
    }
    const finished = this.running;
    this.running = null;
    this.el.stop.hidden = true;
    this.el.start.hidden = false;
    if (finished) {
      const state = (progress && progress.state) || (finished.stopped ? 'stopped early' : 'finished');
      this.el.progress.textContent = `recording ${finished.recording}: ${state}, ${finished.done} / ${finished.total} prompts`;
      await this.loadList();
      if (finished.recording != null) this.open(finished.recording);
    }
  }

  showProgress(p) {
    this.running = p;
    this.el.start.hidden = true;
    this.el.stop.hidden = false;
    const who = p.participant ? `participant ${p.participant}` : 'shared';
    this.el.progress.textContent = `${p.done} / ${p.total}` +
      (p.gesture ? `, now: ${p.gesture}` : ', starting…') + ` · ${who}`;
  }

  // ---------------------------------------------------------- recordings list

  async loadList() {
    let data;
    try {
      data = await api('/api/recordings');
    } catch (err) {
      if (!this.alive) return;
      this.el.list.innerHTML = '';
      const li = document.createElement('li');
      li.className = 'tr-error';
      li.textContent = err.message;
      this.el.list.append(li);
      return;
    }
    if (!this.alive) return;
    const rows = (data && data.recordings) || [];
    this.el.list.innerHTML = rows.length ? '' : '<li class="fine">No recordings yet.</li>';
    for (const r of rows) {
      const li = document.createElement('li');
      li.className = 'tr-rec';
      li.dataset.id = r.id;
      li.tabIndex = 0;
      li.setAttribute('role', 'button');
      if (this.recording && this.recording.id === r.id) li.classList.add('active');
      li.innerHTML = `<b>#${esc(r.id)}</b> <span>${esc(r.participant || 'shared')}</span>
        <span class="fine">${esc((r.gestures || []).join(', '))}</span>
        <span class="tr-status" data-status="${esc(r.status)}">${esc(r.status)}</span>
        <span class="fine">${esc(r.epochs)} epochs · ${esc(r.created_at ? r.created_at.slice(0, 16).replace('T', ' ') : '')}</span>`;
      this.el.list.append(li);
    }
  }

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
  }

  // ---------------------------------------------------------- one recording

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
  }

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
  }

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
      ` · ${esc(c.matched)} epoch${c.matched === 1 ? '' : 's'} with a segment of ${esc(c.labelled)}` +
      (missed.length ? ` · <span class="tr-warn">unfound: ${missed.map((e) => `${esc(e.index + 1)}. ${esc(e.gesture)}`).join(', ')}</span>` : '') +
      ' <span class="fine">(dashed bands on the plot)</span>';
    this.renderReportCuts();
  }

  // In the set's report too: the cuts on its recording (the one open, when it is one).
  renderReportCuts() {
    const node = this.el.report.querySelector('[data-role="report-cuts"]');
    if (!node) return;
    const c = this.cuts;
    const ours = c && this.set && (this.set.recordings || []).includes(c.recording);
    node.hidden = !ours;
    node.textContent = ours ? `Segmenter cuts on recording #${c.recording} (${c.source}): ` +
      `${c.found} segments found / ${c.labelled} epochs labelled, ${c.matched} epochs with their segment` : '';
  }

  setStatus(id, status, render = true) {
    const ep = this.epochs.find((e) => e.id === id);
    if (!ep || ep.status === status) return;
    ep.status = status;
    this.dirty.add(id);
    if (render) { this.renderEpochs(); this.draw(); }
  }

  renderEpochs() {
    const list = this.el.epochs;
    list.innerHTML = '';
    if (!this.epochs.length) list.innerHTML = '<li class="fine">No epochs.</li>';
    for (const ep of this.epochs) {
      const li = document.createElement('li');
      li.className = 'tr-epoch';
      li.dataset.status = ep.status;
      li.dataset.epoch = ep.id;
      li.innerHTML = `<span class="tr-swatch"></span>
        <b>${esc(ep.index + 1)}. ${esc(ep.gesture)}</b>
        <span class="tr-times">${secs(ep.start_ms - this.t0())}–${secs(ep.end_ms - this.t0())} s</span>
        <span class="tr-status" data-status="${esc(ep.status)}">${esc(ep.status)}${this.dirty.has(ep.id) ? ' *' : ''}</span>
        ${ep.found === false ? '<span class="fine">no motion found</span>' : ''}
        ${this.cutWhy(ep)}
        <span class="spacer"></span>
        <button type="button" class="tr-accept" data-epoch-id="${esc(ep.id)}" aria-pressed="${ep.status === 'accepted'}">Accept</button>
        <button type="button" class="tr-reject" data-epoch-id="${esc(ep.id)}" aria-pressed="${ep.status === 'rejected'}">Reject</button>`;
      list.append(li);
    }
    this.el.dirty.textContent = this.dirty.size ? `${this.dirty.size} unsaved change${this.dirty.size > 1 ? 's' : ''}` : '';
  }

  cutWhy(ep) {
    const cut = this.cuts && this.cuts.epochs.find((e) => e.id === ep.id);
    if (!cut || cut.segment != null) return '';
    return `<span class="tr-warn tr-cut-why" data-why="${esc(cut.why)}">segmenter: ${esc(WHY[cut.why] || cut.why)}</span>`;
  }

  async saveEpochs() {
    if (!this.recording) return;
    const id = this.recording.id;
    const changed = this.epochs.filter((e) => this.dirty.has(e.id))
      .map((e) => ({ id: e.id, start_ms: e.start_ms, end_ms: e.end_ms, status: e.status }));
    this.showError(this.el.viewError, null);
    await this.busy(this.el.save, async () => {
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
  }

  async exportCsv() {
    if (!this.recording) return;
    const id = this.recording.id;
    this.showError(this.el.viewError, null);
    try {
      await download(`/api/recordings/${id}/export`, `recording-${id}.csv`);
    } catch (err) {
      this.showError(this.el.viewError, err);
    }
  }

  // ---------------------------------------------------------- the plot

  t0() { const d = this.recording && this.recording.data; return d && d.length ? d[0][0] : 0; }
  t1() { const d = this.recording && this.recording.data; return d && d.length ? d[d.length - 1][0] : 1; }

  geometry() {
    const c = this.el.plot;
    const w = c.clientWidth;
    const h = c.clientHeight;
    const left = PAD.left;
    const right = w - PAD.right;
    const t0 = this.t0();
    const span = Math.max(1, this.t1() - t0);
    return {
      w, h, left, right, t0, span,
      x: (ms) => left + ((ms - t0) / span) * (right - left),
      ms: (x) => t0 + ((x - left) / (right - left)) * span,
    };
  }

  draw() {
    const c = this.el.plot;
    if (!c || !this.recording || this.el.view.hidden) return;
    const dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth;
    const h = c.clientHeight;
    if (!w || !h) return;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
    }
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const geo = this.geometry();
    const data = this.recording.data || [];
    c.dataset.left = geo.left;
    c.dataset.right = geo.right;
    c.dataset.t0 = geo.t0;
    c.dataset.t1 = geo.t0 + geo.span;
    const bandH = (h - PAD.top - PAD.bottom - PAD.gap) / 2;
    const bands = [
      { name: 'accel (m/s²)', top: PAD.top, cols: [1, 2, 3] },
      { name: 'gyro (rad/s)', top: PAD.top + bandH + PAD.gap, cols: [4, 5, 6] },
    ];
    g.font = '12px system-ui, sans-serif';
    g.textBaseline = 'middle';

    this.drawCuts(geo, h);

    // epochs (under the traces)
    for (const ep of this.epochs) {
      const [r, gg, b] = STATUS_COLOURS[ep.status] || STATUS_COLOURS.proposed;
      const x0 = geo.x(ep.start_ms);
      const x1 = geo.x(ep.end_ms);
      g.fillStyle = `rgba(${r},${gg},${b},0.16)`;
      g.fillRect(x0, PAD.top, x1 - x0, h - PAD.top - PAD.bottom);
      g.strokeStyle = `rgba(${r},${gg},${b},0.95)`;
      g.lineWidth = this.drag && this.drag.id === ep.id ? 3 : 2;
      g.beginPath();
      g.moveTo(x0, PAD.top); g.lineTo(x0, h - PAD.bottom);
      g.moveTo(x1, PAD.top); g.lineTo(x1, h - PAD.bottom);
      g.stroke();
      g.fillStyle = `rgb(${r},${gg},${b})`;
      g.textAlign = 'center';
      g.fillText(ep.gesture, (x0 + x1) / 2, PAD.top - 8);
    }

    // bands and traces
    for (const band of bands) {
      let lo = Infinity;
      let hi = -Infinity;
      for (const row of data) for (const k of band.cols) { if (row[k] < lo) lo = row[k]; if (row[k] > hi) hi = row[k]; }
      if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
      if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
      const y = (v) => band.top + bandH - ((v - lo) / (hi - lo)) * bandH;
      g.strokeStyle = '#273244';
      g.lineWidth = 1;
      g.strokeRect(geo.left, band.top, geo.right - geo.left, bandH);
      g.fillStyle = '#94a3b8';
      g.textAlign = 'right';
      g.fillText(hi.toFixed(1), geo.left - 6, band.top + 6);
      g.fillText(lo.toFixed(1), geo.left - 6, band.top + bandH - 6);
      g.save();
      g.translate(12, band.top + bandH / 2);
      g.rotate(-Math.PI / 2);
      g.textAlign = 'center';
      g.fillText(band.name, 0, 0);
      g.restore();
      const step = Math.max(1, Math.floor(data.length / ((geo.right - geo.left) * 2)));
      band.cols.forEach((k) => {
        g.strokeStyle = CHANNEL_COLOURS[k - 1];
        g.lineWidth = 1.25;
        g.beginPath();
        for (let i = 0; i < data.length; i += step) {
          const px = geo.x(data[i][0]);
          const py = y(data[i][k]);
          if (i === 0) g.moveTo(px, py); else g.lineTo(px, py);
        }
        g.stroke();
      });
    }

    // legend
    const names = (this.recording.columns || ['t_ms', 'ax', 'ay', 'az', 'gx', 'gy', 'gz']).slice(1);
    g.textAlign = 'left';
    let lx = geo.left;
    names.forEach((n, i) => {
      g.fillStyle = CHANNEL_COLOURS[i];
      g.fillRect(lx, 6, 12, 3);
      g.fillText(n, lx + 15, 8);
      lx += 44;
    });

    // prompt marks
    g.setLineDash([4, 4]);
    for (const [gesture, t] of this.recording.prompts || []) {
      const px = geo.x(t);
      g.strokeStyle = 'rgba(56,189,248,0.7)';
      g.lineWidth = 1;
      g.beginPath(); g.moveTo(px, PAD.top); g.lineTo(px, h - PAD.bottom); g.stroke();
      g.fillStyle = '#38bdf8';
      g.beginPath(); g.moveTo(px, h - PAD.bottom); g.lineTo(px - 5, h - PAD.bottom + 7); g.lineTo(px + 5, h - PAD.bottom + 7); g.fill();
      void gesture;
    }
    g.setLineDash([]);

    // time axis (s from the start)
    const seconds = geo.span / 1000;
    const tick = [0.5, 1, 2, 5, 10, 20, 30, 60, 120].find((s) => seconds / s <= 12) || 300;
    g.fillStyle = '#94a3b8';
    g.textAlign = 'center';
    for (let s = 0; s <= seconds + 1e-9; s += tick) {
      const px = geo.x(geo.t0 + s * 1000);
      g.fillText(`${+s.toFixed(1)}`, px, h - 8);
    }
    g.textAlign = 'right';
    g.fillText('t (s)', geo.left - 8, h - 8);
  }

  // The cuts as bands over the plot (elements, so that they can be pointed at): dashed
  // edges, blue when the segment performs an epoch, red when it performs none.
  drawCuts(geo, h) {
    const layer = this.el.cutBands;
    layer.innerHTML = '';
    layer.style.top = `${this.el.plot.offsetTop}px`;
    layer.style.height = `${h}px`;
    const c = this.cuts;
    this.el.plot.dataset.cuts = c ? c.segments.length : '';
    if (!c) return;
    c.segments.forEach((seg, i) => {
      const x0 = geo.x(seg.start_s * 1000);
      const x1 = Math.max(x0 + 2, geo.x(seg.end_s * 1000));
      const rgb = seg.epoch == null ? CUT_COLOURS.unmatched : CUT_COLOURS.matched;
      const band = document.createElement('div');
      band.className = 'tr-cut';
      band.dataset.start = seg.start_s;
      band.dataset.end = seg.end_s;
      band.dataset.epoch = seg.epoch == null ? '' : seg.epoch;
      band.title = `segment ${i + 1}: ${secs(seg.start_s * 1000 - geo.t0)}–${secs(seg.end_s * 1000 - geo.t0)} s, ` +
        (seg.epoch == null ? 'no epoch' : `epoch ${seg.epoch + 1} (${seg.gesture})`);
      Object.assign(band.style, {
        position: 'absolute', left: `${x0}px`, width: `${x1 - x0}px`, top: `${PAD.top - 4}px`,
        bottom: `${PAD.bottom - 4}px`, background: `rgba(${rgb},0.10)`,
        borderLeft: `2px dashed rgba(${rgb},0.9)`, borderRight: `2px dashed rgba(${rgb},0.9)`,
        borderTop: `4px solid rgba(${rgb},0.9)`, boxSizing: 'border-box',
      });
      layer.append(band);
    });
  }

  hit(e) {
    const geo = this.geometry();
    const rect = this.el.plot.getBoundingClientRect();
    const x = e.clientX - rect.left;
    let best = null;
    for (const ep of this.epochs) {
      for (const edge of ['start_ms', 'end_ms']) {
        const d = Math.abs(geo.x(ep[edge]) - x);
        if (d <= HANDLE_PX && (!best || d < best.d)) best = { id: ep.id, edge, d };
      }
    }
    return { best, x, geo };
  }

  pointerDown(e) {
    if (!this.recording) return;
    const { best } = this.hit(e);
    if (!best) return;
    e.preventDefault();
    this.drag = { id: best.id, edge: best.edge, pointerId: e.pointerId };
    try { this.el.plot.setPointerCapture(e.pointerId); } catch { /* ignore */ }
    this.draw();
  }

  pointerMove(e) {
    if (!this.drag) {
      if (this.recording && e.pointerType === 'mouse') this.el.plot.style.cursor = this.hit(e).best ? 'ew-resize' : '';
      return;
    }
    if (e.pointerId !== this.drag.pointerId) return;
    e.preventDefault();
    const { x, geo } = this.hit(e);
    const ep = this.epochs.find((p) => p.id === this.drag.id);
    if (!ep) return;
    let ms = Math.round(geo.ms(x));
    if (this.drag.edge === 'start_ms') ms = Math.min(Math.max(ms, this.t0()), ep.end_ms - MIN_EPOCH_MS);
    else ms = Math.max(Math.min(ms, this.t1()), ep.start_ms + MIN_EPOCH_MS);
    if (ms !== ep[this.drag.edge]) {
      ep[this.drag.edge] = ms;
      this.dirty.add(ep.id);
      this.draw();
    }
  }

  pointerUp(e) {
    if (!this.drag || e.pointerId !== this.drag.pointerId) return;
    this.drag = null;
    try { this.el.plot.releasePointerCapture(e.pointerId); } catch { /* ignore */ }
    this.renderEpochs();
    this.draw();
  }

  // ---------------------------------------------------------- template sets

  async buildSet() {
    if (!this.recording) return;
    const rec = this.recording;
    this.showError(this.el.viewError, null);
    if (this.dirty.size) {
      this.showError(this.el.viewError, new Error('Save the epoch changes first: the set is built from the saved epochs.'));
      return;
    }
    await this.busy(this.el.build, async () => {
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
  }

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
    const acc = typeof own.loo_accuracy === 'number' ? `${(own.loo_accuracy * 100).toFixed(1)} %` : '—';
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
      const verified = v ? `<div class="fine tr-verified-line">verified: ${esc((v.clusters || []).length)} template${(v.clusters || []).length === 1 ? '' : 's'}
          · DTW limit ${Number(v.limit).toFixed(3)}${v.own_beyond_limit ? ` · <span class="tr-warn">${esc(v.own_beyond_limit)} beyond</span>` : ''}
          ${v.wait_s ? ` · waits ${Number(v.wait_s).toFixed(2)} s` : ''}</div>` : '';
      return `<div class="tr-gesture" data-gesture="${esc(name)}">
        <div><b>${esc(name)}</b> <span class="fine">${esc(info.epochs)} epochs · threshold
          <b class="tr-thr">${Number(info.threshold).toFixed(3)}</b>${info.null_p99 == null ? '' : ` · null p99 ${Number(info.null_p99).toFixed(3)}`}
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
  }

  methodColumn(method, m, own) {
    const labels = m.labels || [];
    const conf = m.confusion || [];
    const rejected = m.rejected || [];
    const anyRejected = rejected.some((n) => n > 0);
    const max = Math.max(1, ...conf.flat());
    const acc = typeof m.loo_accuracy === 'number' ? `${(m.loo_accuracy * 100).toFixed(1)} %` : '—';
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
    const pct = (x) => (typeof x === 'number' ? `${(x * 100).toFixed(0)} %` : '—');
    const replay = rp ? `<p class="fine tr-replay" data-role="replay">On the recording: found ${esc(rp.found)} of ${esc(rp.gestures)}
        (recall ${pct(rp.recall)}), precision ${pct(rp.precision)}, ${esc(rp.false)} false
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
  }

  async downloadConfusion(method, button) {
    if (!this.set) return;
    const id = this.set.id;
    this.showError(this.el.reportError, null);
    await this.busy(button, async () => {
      try {
        await download(`/api/template-sets/${id}/confusion.svg?method=${encodeURIComponent(method)}`,
          `template-set-${id}-${method}-confusion.svg`);
      } catch (err) {
        this.showError(this.el.reportError, err);
      }
    });
  }

  async activateSet() {
    if (!this.set) return;
    this.showError(this.el.reportError, null);
    await this.busy(this.el.activate, async () => {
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
  }

  async useForRig() {
    const participant = this.set ? (this.set.participant ?? null)
      : (this.recording ? this.recording.participant ?? null : null);
    this.showError(this.el.reportError, null);
    await this.busy(this.el.use, async () => {
      try {
        const state = await api(rigPath(this.rig, '/participant'), { method: 'PUT', body: { participant } });
        if (!this.alive) return;
        this.showSource(state);
      } catch (err) {
        this.showError(this.el.reportError, err);
      }
    });
  }

  async loadSource() {
    try {
      const state = await api(rigPath(this.rig));
      if (this.alive) this.showSource(state);
    } catch (err) {
      if (this.alive) this.el.source.textContent = err.message;
    }
  }

  showSource(state) {
    const t = (state && (state.templates || (state.state && state.state.templates))) || null;
    if (!t) { this.el.source.textContent = '—'; return; }
    this.el.source.dataset.source = t.source || '';
    this.el.source.textContent = `${t.source || '—'}` + (t.participant ? ` · participant ${t.participant}` : ' · no participant');
    // A set the server could not use was passed over: say which and why.
    const problems = t.problems || [];
    this.el.sourceProblems.textContent = problems.join(' ');
    this.el.sourceProblems.hidden = problems.length === 0;
  }
}
