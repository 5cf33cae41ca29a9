// WristPilot console: the linear and angular velocity gauges shown on the Live and
// Remote pages, and the number formatting they share. gaugesMarkup(prefix) is the
// gauges' card (element ids `${prefix}v`, `${prefix}omega`, `${prefix}omega-deg`; the
// page's own `extra` HTML at its foot);
// new VelocityGauges(root, prefix).show(state) fills them from a rig state
// (v, omega and limits.v_max / limits.omega_max), each reading labelled "measured" or
// "commanded" from driver.speed_source: a robot without odometry only says what it was
// told, and the experimenter must not read that as how fast it goes.

const RAD2DEG = 180 / Math.PI;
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
    const q = (sel) => root.querySelector(sel);
    this.el = {
      v: q(`#${prefix}v`), omega: q(`#${prefix}omega`), omegaDeg: q(`#${prefix}omega-deg`),
      vGauge: q('[data-role="v-gauge"]'), omegaGauge: q('[data-role="omega-gauge"]'),
      vMax: q('[data-role="v-max"]'), omegaMax: q('[data-role="omega-max"]'),
      sources: [...root.querySelectorAll('[data-role="speed-source"]')],
    };
  }

  show(state) {
    const limits = state.limits || {};
    const vMax = positive(limits.v_max, 0.7);
    const wMax = positive(limits.omega_max, 3.5);
    const v = finite(state.v);
    const w = finite(state.omega);
    this.el.v.textContent = fmt(v, 2);
    this.el.omega.textContent = fmt(w, 2);
    this.el.omegaDeg.textContent = fmt(w * RAD2DEG, 1);
    this.el.vMax.textContent = `±${fmt(vMax, 2)} m/s`;
    this.el.omegaMax.textContent = `±${fmt(wMax, 2)} rad/s`;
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

export function finite(x) {
  return typeof x === 'number' && Number.isFinite(x) ? x : 0;
}

function positive(x, fallback) {
  return typeof x === 'number' && x > 0 ? x : fallback;
}

/** Fixed decimals with an ASCII minus and no "-0.00". */
export function fmt(x, digits) {
  const s = x.toFixed(digits);
  return Number(s) === 0 ? (0).toFixed(digits) : s;
}

function setBar(gauge, fraction) {
  const f = Math.max(-1, Math.min(1, fraction));
  const fill = gauge.querySelector('.fill');
  fill.style.left = `${50 + Math.min(0, f) * 50}%`;
  fill.style.width = `${Math.abs(f) * 50}%`;
  gauge.classList.toggle('saturated', Math.abs(fraction) >= 0.999);
}
