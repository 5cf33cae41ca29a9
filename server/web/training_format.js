// The training page's text helpers, shared by its modules (training.js and training_*.js).

export const esc = (s) => String(s ?? '').replace(/[&<>"']/g, (c) => ({
  '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
export const secs = (ms) => (ms / 1000).toFixed(2);
