// The big E-STOP buttons' release guard (Live and Remote pages): for a moment after a
// tap engages the E-STOP, the button does not release it, so the second tap of a
// panicked double press cannot undo the first. data-guard="on" shows it (style.css).

export const ESTOP_RELEASE_GUARD_MS = 1500;

/** The button has just engaged the E-STOP: it does not release for a while. */
export function guardRelease(button) {
  button.dataset.guard = 'on';
  clearTimeout(button.guardTimer);
  button.guardTimer = setTimeout(() => { delete button.dataset.guard; }, ESTOP_RELEASE_GUARD_MS);
}

/** Whether a release from this button is to be ignored now. */
export function releaseGuarded(button) {
  return button.dataset.guard === 'on';
}
