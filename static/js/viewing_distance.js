// The viewing-distance estimate (`requirements.viewing_distance`), as the virtual chinrest of
// Li, Joo, Yeatman & Reinecke (2020, Sci. Rep. 10:904, doi:10.1038/s41598-019-57204-1) and
// jsPsych's virtual-chinrest plugin (https://www.jspsych.org/plugins/jspsych-virtual-chinrest/)
// run it: (1) the participant resizes a picture of a card to a real ID-1 card (85.60 mm wide),
// which gives CSS pixels per mm; (2) with the right eye closed, the left eye fixates a square
// while a dot moves leftwards from it, and a press says when the dot vanished into the blind
// spot, about 13.5 degrees from fixation; dot-to-square distance / tan(13.5 deg) is the
// distance. The page sends the raw measures; the server computes and stores the estimate
// (avlab_core/viewing_distance.py), so this module only measures, and converts degrees to px.

import { announce } from "./announce.js";
import { overlayOpen } from "./overlays.js";
import { h } from "./kinds/common.js";

export const CARD_WIDTH_MM = 85.6;
export const CARD_HEIGHT_MM = 53.98;
const CARD_STEP_PX = 1; // one arrow key press: a fine enough match (0.3 mm on most screens)
const DOT_START_MM = 20; // the dot begins this far left of the square
const DOT_SPEED_MM_S = 40; // a sweep to 13.5 deg at 60 cm takes about 3.6 s
const DOT_STEP_MM = 2; // one press of "Move the dot" with reduced motion

/** Return the CSS pixels spanning `degrees` of visual angle (centred on the line of sight)
 * at `viewing.viewing_distance_cm` on a screen of `viewing.px_per_mm`; null unmeasured. */
export function degreesToPx(degrees, viewing) {
  if (!viewing || !viewing.px_per_mm || !viewing.viewing_distance_cm) return null;
  const mm = 2 * viewing.viewing_distance_cm * 10 * Math.tan((degrees * Math.PI) / 360);
  return mm * viewing.px_per_mm;
}

/** The card's starting width: 96 CSS px per inch, what a desktop screen is meant to give. */
export function startingCardPx() {
  return Math.round((CARD_WIDTH_MM * 96) / 25.4);
}

/** Whether the participant asked for reduced motion: the dot is then moved by them. */
function stillMotion() {
  return typeof matchMedia === "function" && matchMedia("(prefers-reduced-motion: reduce)").matches;
}

/**
 * The card step: resolves the card's width in CSS pixels once the participant says it
 * matches. A range input (arrow keys, dragging, a tap) resizes it; on a narrow screen the card
 * stands upright so its long side fits.
 */
export function measureCard({ t, mount, touch }) {
  return new Promise((resolve) => {
    const upright = window.innerWidth < 600;
    const maxPx = Math.max(300, Math.floor(upright ? window.innerHeight * 0.8 : window.innerWidth - 48));
    const card = h("div", { class: `viewing-card${upright ? " upright" : ""}`, id: "viewing-card-image",
      role: "img", "aria-label": t("viewing.card_picture") });
    const slider = h("input", { type: "range", id: "card-size", min: "120", max: String(maxPx),
      step: String(CARD_STEP_PX), value: String(Math.min(maxPx, startingCardPx())),
      "aria-describedby": "viewing-card-text" });
    const label = h("label", { for: "card-size", text: t("viewing.card_size") });
    const done = h("button", { class: "primary", type: "button", id: "card-done" }, t("viewing.card_done"));
    const size = () => {
      const long = Number(slider.value);
      const short = (long * CARD_HEIGHT_MM) / CARD_WIDTH_MM;
      card.style.width = `${upright ? short : long}px`;
      card.style.height = `${upright ? long : short}px`;
      card.dataset.widthPx = String(long);
    };
    slider.addEventListener("input", size);
    size();
    mount(h("div", { class: "intro viewing", id: "viewing-card" },
      h("h1", { text: t("viewing.card_heading") }),
      h("p", { id: "viewing-card-text", text: t(touch ? "viewing.card_text_touch" : "viewing.card_text") }),
      label, slider, card, done));
    slider.focus();
    done.addEventListener("click", () => resolve(Number(slider.value)), { once: true });
  });
}

/**
 * The blind-spot step: `repetitions` sweeps of the dot; resolves the dot-to-square distance
 * (CSS px, centre to centre) at each press. A sweep that reaches the edge unseen is repeated.
 * Space or the "It vanished" button records; with reduced motion the dot moves only when the
 * participant moves it (the left arrow key or "Move the dot").
 */
export function measureBlindSpot({ t, mount, pxPerMm, repetitions, touch }) {
  const still = stillMotion();
  const how = t(touch ? "viewing.spot_tap" : "viewing.spot_press");
  const text = t(still ? "viewing.spot_text_still" : "viewing.spot_text", { how, n: repetitions });
  const square = h("div", { class: "spot-square", id: "spot-square", "aria-hidden": "true" });
  const dot = h("div", { class: "spot-dot", id: "spot-dot", "aria-hidden": "true", hidden: true });
  const field = h("div", { class: "spot-field", id: "spot-field" }, dot, square);
  const progress = h("p", { class: "muted", id: "spot-progress" });
  const problem = h("p", { class: "problem", id: "spot-edge", hidden: true, text: t("viewing.edge") });
  const start = h("button", { class: "primary", type: "button", id: "spot-start" }, t("viewing.start"));
  const move = still ? h("button", { type: "button", id: "spot-move", disabled: true }, t("viewing.move")) : null;
  const vanished = h("button", { type: "button", id: "spot-vanished", disabled: true }, t("viewing.vanished"));
  mount(h("div", { class: "intro viewing", id: "viewing-blind-spot" },
    h("h1", { text: t("viewing.spot_heading") }),
    h("p", { id: "spot-text", text }),
    field, progress, problem,
    h("div", { class: "trial-tools" }, start, move, vanished)));
  start.focus();

  const found = [];
  let offsetPx = 0; // the dot's centre's distance from the square's centre now
  let running = false;
  let last = null;
  // The dot is placed by its centre's distance from the field's right edge.
  const squareCentre = () => field.clientWidth - (square.offsetLeft + square.offsetWidth / 2);
  const place = () => { dot.style.right = `${squareCentre() + offsetPx - dot.offsetWidth / 2}px`; };
  const room = () => field.clientWidth - squareCentre() - dot.offsetWidth / 2;
  const showProgress = () => {
    progress.textContent = t("viewing.progress", { done: found.length, n: repetitions });
  };
  showProgress();

  return new Promise((resolve) => {
    const stop = () => {
      running = false;
      vanished.disabled = true;
      if (move) move.disabled = true;
      start.disabled = false;
      dot.hidden = true;
    };
    const edge = () => {
      stop();
      problem.hidden = false;
      announce(t("viewing.edge"));
      start.focus();
    };
    const step = (px) => {
      offsetPx += px;
      if (offsetPx > room()) { edge(); return; }
      place();
    };
    function frame(now) {
      if (!running) return;
      // Under an overlay (fullscreen left) the participant is not looking: the sweep is void.
      if (overlayOpen()) { stop(); return; }
      // A long gap between frames (the tab was hidden) is no sweep the participant watched.
      if (last !== null && now - last > 250) { stop(); start.focus(); return; }
      if (last !== null) step(((now - last) / 1000) * DOT_SPEED_MM_S * pxPerMm);
      last = now;
      if (running) requestAnimationFrame(frame);
    }
    const begin = () => {
      problem.hidden = true;
      offsetPx = DOT_START_MM * pxPerMm;
      dot.hidden = false;
      place();
      running = true;
      start.disabled = true;
      vanished.disabled = false;
      if (move) move.disabled = false;
      vanished.focus();
      last = null;
      if (!still) requestAnimationFrame(frame);
    };
    function onKey(event) {
      if (!running) return;
      // The focused "It vanished" button clicks itself on Space and Enter (twice otherwise).
      if (event.target === vanished && (event.code === "Space" || event.code === "Enter")) return;
      if (event.code === "Space") { event.preventDefault(); record(); }
      if (still && event.code === "ArrowLeft") { event.preventDefault(); step(DOT_STEP_MM * pxPerMm); }
    }
    const record = () => {
      if (!running) return;
      found.push(Math.round(offsetPx * 10) / 10);
      stop();
      showProgress();
      announce(progress.textContent);
      if (found.length >= repetitions) {
        document.removeEventListener("keydown", onKey);
        resolve(found);
        return;
      }
      start.focus();
    };
    document.addEventListener("keydown", onKey);
    start.addEventListener("click", begin);
    vanished.addEventListener("click", record);
    if (move) move.addEventListener("click", () => { if (running) step(DOT_STEP_MM * pxPerMm); });
  });
}
