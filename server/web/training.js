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
// The page's parts, each mixed into TrainingPage: training_recording.js (the recording
// panel and list), training_epochs.js (one recording's epochs and the segmenter's cuts),
// training_plot.js (its plot), training_sets.js (template sets and the rig's source).

import { q, showError } from './dom.js';
import { epochReview } from './training_epochs.js';
import { streamPlot } from './training_plot.js';
import { GESTURES, recordingPanel } from './training_recording.js';
import { METHODS, templateSets } from './training_sets.js';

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
    this.el = {
      participant: q('#tr-participant', el), reps: q('#tr-reps', el), period: q('#tr-period', el),
      start: q('#tr-start', el), stop: q('#tr-stop', el), progress: q('#tr-progress', el),
      startError: q('[data-role="start-error"]', el),
      list: q('#tr-recordings', el), importFile: q('#tr-import', el),
      view: q('[data-role="view"]', el), viewTitle: q('[data-role="view-title"]', el),
      plot: q('#tr-plot', el), cutBands: q('#tr-cuts', el), cutsLine: q('[data-role="cuts"]', el),
      epochs: q('#tr-epochs', el), acceptAll: q('#tr-accept-all', el),
      save: q('#tr-save', el), dirty: q('[data-role="dirty"]', el), exportBtn: q('#tr-export', el),
      build: q('#tr-build', el), method: q('#tr-method', el), viewError: q('[data-role="view-error"]', el),
      reportCard: q('[data-role="report-card"]', el), report: q('#tr-report', el),
      activate: q('#tr-activate', el), use: q('#tr-use', el), setState: q('[data-role="set-state"]', el),
      reportError: q('[data-role="report-error"]', el),
      source: q('#tr-source', el), sourceProblems: q('#tr-source-problems', el),
      rigName: q('[data-role="rig"]', el),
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

  /** The kit's showError; an error for want of the server also shows the page offline. */
  showError(node, err) {
    showError(node, err);
    if (node && err && err.status === 0) this.ctx.setLive('offline');
  }
}

Object.assign(TrainingPage.prototype, recordingPanel, epochReview, streamPlot, templateSets);
