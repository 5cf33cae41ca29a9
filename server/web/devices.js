// WristPilot console: the Devices page. The paired watches (revoke a token: its watch is
// disconnected at once and must pair again) and, per rig, who controls it: take control
// from the watch (it is disconnected and kept out; the robot stops) and give it back,
// and each rig's pairing code, or that pairing is locked after too many wrong codes.
// Each watch is named by what it says it is (the `device` text of its hello) and shown
// with the address it last connected from.

import { api, rigPath } from './api.js';
import { busy, fill, h } from './dom.js';
import { dateTime } from './format.js';

export class DevicesPage {
  constructor(ctx) {
    this.ctx = ctx;
    this.alive = false;
  }

  mount(el) {
    this.alive = true;
    this.root = h('section', { className: 'devices-page', id: 'devices-page' });
    el.replaceChildren(this.root);
    this.ctx.setLive('live');
    this.load();
  }

  unmount() { this.alive = false; }

  async load() {
    let devices, rigs;
    try {
      [devices, rigs] = await Promise.all([api('/api/devices'), api('/api/rigs')]);
    } catch (err) {
      if (!this.alive) return;
      fill(this.root, h('p', { className: 'sx-error' }, `Could not load the devices: ${err.message}`));
      return;
    }
    if (!this.alive) return;
    const list = rigs.rigs || [];
    // A rig whose pairing cannot be read still shows; its cell says so.
    const pairings = await Promise.all(list.map((rig) => api(rigPath(rig.rig, '/pairing'))
      .catch((err) => ({ error: err.message }))));
    if (!this.alive) return;
    list.forEach((rig, i) => { rig.pairing = pairings[i]; });
    fill(this.root,
      h('h1', {}, 'Devices and control'),
      this.controlCard(list),
      this.devicesCard(devices.devices || []));
  }

  pairingCell(pairing) {
    if (!pairing) return h('td', {}, '—');
    if (pairing.error) return h('td', { className: 'sx-error' }, `could not fetch: ${pairing.error}`);
    if (pairing.locked_for > 0) {
      return h('td', { className: 'sx-error', dataset: { role: 'pairing-locked' } },
        `pairing locked for ${Math.ceil(pairing.locked_for)} s after too many wrong codes`);
    }
    return h('td', {}, h('span', { className: 'code' }, pairing.code || '------'));
  }

  controlCard(rigs) {
    const rows = rigs.map((rig) => {
      const watch = rig.watch || {};
      const take = h('button', { type: 'button', className: 'danger', dataset: { rig: rig.rig, action: 'take' } },
        'Take control');
      const give = h('button', { type: 'button', dataset: { rig: rig.rig, action: 'give' } }, 'Give back');
      take.addEventListener('click', () => busy(take, () => this.control(rig.rig, 'POST')));
      give.addEventListener('click', () => busy(give, () => this.control(rig.rig, 'DELETE')));
      return h('tr', { dataset: { rig: rig.rig } },
        h('th', { scope: 'row' }, rig.rig),
        h('td', {}, watch.connected ? `watch ${watch.device || ''} (${watch.hand})` : 'no watch'),
        h('td', {}, rig.input === 'remote' ? 'remote control' : rig.mode),
        this.pairingCell(rig.pairing),
        h('td', { className: 'actions' }, take, give));
    });
    return h('div', { className: 'card sx-card' },
      h('h2', {}, 'Who controls each rig'),
      h('p', { className: 'fine' }, 'Taking control disconnects the watch and stops the robot; that watch ' +
        'cannot reconnect until you give control back. Another paired watch may connect meanwhile.'),
      h('table', { className: 'sx-table' },
        h('thead', {}, h('tr', {}, ['Rig', 'Watch', 'Mode', 'Pairing', ''].map((x) => h('th', { scope: 'col' }, x)))),
        h('tbody', {}, rows)));
  }

  devicesCard(devices) {
    const rows = devices.map((d) => {
      const revoke = h('button', { type: 'button', className: 'danger', disabled: d.revoked,
        dataset: { device: String(d.id) } }, d.revoked ? 'Revoked' : 'Revoke');
      revoke.addEventListener('click', () => busy(revoke, () => this.revoke(d)));
      return h('tr', { dataset: { device: String(d.id) }, className: d.revoked ? 'revoked' : '' },
        h('td', { className: 'num' }, String(d.id)),
        h('td', {}, d.rig),
        this.deviceCell(d),
        h('td', {}, dateTime(d.created_at)),
        h('td', {}, d.last_seen_at ? dateTime(d.last_seen_at) : 'never',
          d.last_address ? h('div', { className: 'fine', dataset: { role: 'address' } }, `from ${d.last_address}`) : null),
        h('td', {}, d.revoked ? 'revoked' : d.connected ? 'connected' : 'paired'),
        h('td', { className: 'actions' }, revoke));
    });
    return h('div', { className: 'card sx-card' },
      h('h2', {}, 'Paired watches'),
      devices.length
        ? h('table', { className: 'sx-table', id: 'devices-table' },
          h('thead', {}, h('tr', {}, ['#', 'Rig', 'Device', 'Paired', 'Last seen (from)', 'State', '']
            .map((x) => h('th', { scope: 'col' }, x)))),
          h('tbody', {}, rows))
        : h('p', { className: 'fine' }, 'No watch has paired yet.'));
  }

  /** What the watch says it is (its hello's text, as of its last connection), and what
   *  it said at pairing when that differs. */
  deviceCell(d) {
    const said = d.device || '';
    const paired = d.description || '';
    return h('td', { dataset: { role: 'device' } },
      h('span', { dataset: { role: 'device-name' } }, said || paired || '—'),
      said && paired && paired !== said ? h('div', { className: 'fine' }, `paired as ${paired}`) : null,
      !said && !d.last_seen_at ? h('div', { className: 'fine' }, 'not connected yet') : null);
  }

  async control(rig, method) {
    try {
      await api(rigPath(rig, '/control'), { method });
      this.ctx.notify(method === 'POST' ? `You control rig ${rig}: its watch was disconnected.`
        : `Rig ${rig}: its watch may connect again.`);
    } catch (err) {
      this.ctx.notify(`Rig ${rig}: ${err.message}`, 'error');
    }
    await this.load();
  }

  async revoke(device) {
    if (!window.confirm(`Revoke watch #${device.id} (${device.device || device.description || device.rig})? It will have to pair again.`)) return;
    try {
      await api(`/api/devices/${device.id}/revoke`, { method: 'POST' });
      this.ctx.notify(`Watch #${device.id} revoked.`);
    } catch (err) {
      this.ctx.notify(`Watch #${device.id}: ${err.message}`, 'error');
    }
    await this.load();
  }
}
