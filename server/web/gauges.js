// WristPilot console: the linear and angular velocity gauges shown on the Live and
// Remote pages. gaugesMarkup(prefix) is the gauges' card (element ids `${prefix}v`,
// `${prefix}omega`, `${prefix}omega-deg`; the page's own `extra` HTML at its foot);
// new VelocityGauges(root, prefix).show(state) fills them from a rig state
// (v, omega and limits.v_max / limits.omega_max), each reading labelled "measured" or
// "commanded" from driver.speed_source: a robot without odometry only says what it was
// told, and the experimenter must not read that as how fast it goes.

import { q, qa } from './dom.js';
import { degrees, finite, fixed } from './format.js';

const SPEED_SOURCES = {
  measured: { label: 'measured', title: 'as the robot reports it (odometry)' },
  commanded: { label: 'commanded', title: 'the last command sent: the robot reports no odometry, it may not be moving' },
};

export function gaugesMarkup(prefix = '', extra = '') {
  return `
        <section class="card gauges">
          <div class="gauge" data-role="v-gauge">
            <div class="gauge-head">
              <h2>Linear velocity</h2>
              <span class="reading"><b id="${prefix}v">0.00</b> m/s <span class="sub speed-source" data-role="speed-source"></span></span>
            </div>
            <div class="bar"><span class="fill"></span><span class="zero"></span></div>
            <div class="bar-ends"><span>back</span><span data-role="v-max"></span><span>forward</span></div>
          </div>
          <div class="gauge" data-role="omega-gauge">
            <div class="gauge-head">
              <h2>Angular velocity</h2>
              <span class="reading"><b id="${prefix}omega">0.00</b> rad/s <span class="sub">(<span id="${prefix}omega-deg">0.0</span>&nbsp;°/s)</span> <span class="sub speed-source" data-role="speed-source"></span></span>
            </div>
            <div class="bar"><span class="fill"></span><span class="zero"></span></div>
            <div class="bar-ends"><span>◀ left</span><span data-role="omega-max"></span><span>right ▶</span></div>
          </div>
          ${extra}
        </section>`;
}

export class VelocityGauges {
  constructor(root, prefix = '') {
    this.el = {
      v: q(`#${prefix}v`, root), omega: q(`#${prefix}omega`, root), omegaDeg: q(`#${prefix}omega-deg`, root),
      vGauge: q('[data-role="v-gauge"]', root), omegaGauge: q('[data-role="omega-gauge"]', root),
      vMax: q('[data-role="v-max"]', root), omegaMax: q('[data-role="omega-max"]', root),
      sources: qa('[data-role="speed-source"]', root),
    };
  }

  show(state) {
    const limits = state.limits || {};
    const vMax = positive(limits.v_max, 0.7);
    const wMax = positive(limits.omega_max, 3.5);
    const v = finite(state.v);
    const w = finite(state.omega);
    this.el.v.textContent = fixed(v, 2);
    this.el.omega.textContent = fixed(w, 2);
    this.el.omegaDeg.textContent = fixed(degrees(w), 1);
    this.el.vMax.textContent = `±${fixed(vMax, 2)} m/s`;
    this.el.omegaMax.textContent = `±${fixed(wMax, 2)} rad/s`;
    const source = SPEED_SOURCES[state.driver?.speed_source];
    for (const label of this.el.sources) {
      label.textContent = source ? source.label : '';
      label.title = source ? source.title : '';
      label.dataset.source = state.driver?.speed_source ?? '';
    }
    setBar(this.el.vGauge, v / vMax);
    setBar(this.el.omegaGauge, -w / wMax); // positive omega turns left: draw it to the left
  }
}

function positive(x, fallback) {
  return typeof x === 'number' && x > 0 ? x : fallback;
}

function setBar(gauge, fraction) {
  const f = Math.max(-1, Math.min(1, fraction));
  const fill = q('.fill', gauge);
  fill.style.left = `${50 + Math.min(0, f) * 50}%`;
  fill.style.width = `${Math.abs(f) * 50}%`;
  gauge.classList.toggle('saturated', Math.abs(fraction) >= 0.999);
}
