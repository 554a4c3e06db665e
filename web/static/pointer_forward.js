// Drag moves reach the studio without waiting for the next frame.
//
// Chromium dispatches pointermove with the next animation frame, so with a slow WebGL frame (software
// rendering: about 100 ms) a drag of the probe gizmo waits that long before the page sees it, and the
// robot moves that much later. pointerrawupdate is dispatched as soon as the input arrives (in secure
// contexts: 127.0.0.1, localhost). While a button is held, each raw update is re-dispatched at once as a
// pointermove to the same target, and the frame-aligned pointermove that follows at the same position is
// dropped, so every listener still sees each position once, only sooner. Hover moves (no button) and
// browsers without pointerrawupdate are left exactly as they were.
(() => {
  "use strict";
  if (!("onpointerrawupdate" in window)) return;
  const forwarded = new Map(); // pointerId -> "clientX,clientY" last re-dispatched
  const where = (event) => `${event.clientX},${event.clientY}`;
  window.addEventListener(
    "pointerrawupdate",
    (event) => {
      if (!event.isTrusted || event.buttons === 0) return;
      forwarded.set(event.pointerId, where(event));
      event.target.dispatchEvent(new PointerEvent("pointermove", event));
    },
    true,
  );
  window.addEventListener(
    "pointermove",
    (event) => {
      if (event.isTrusted && forwarded.get(event.pointerId) === where(event)) {
        event.stopImmediatePropagation();
      }
    },
    true,
  );
  for (const type of ["pointerup", "pointercancel"]) {
    window.addEventListener(type, (event) => forwarded.delete(event.pointerId), true);
  }
})();
