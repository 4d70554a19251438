// Node's built-in test runner (node --test): the viewing-distance module's arithmetic.
import { test } from "node:test";
import assert from "node:assert/strict";

const { degreesToPx, startingCardPx } = await import("../../static/js/viewing_distance.js");

test("degrees of visual angle become CSS pixels at the measured distance", () => {
  // 1 degree at 57.29 cm is 10 mm: 40 px at 4 px per mm.
  assert.ok(Math.abs(degreesToPx(1, { px_per_mm: 4, viewing_distance_cm: 57.29 }) - 40) < 0.01);
  const wide = 2 * 600 * Math.tan((10 * Math.PI) / 180) * 4;
  assert.ok(Math.abs(degreesToPx(20, { px_per_mm: 4, viewing_distance_cm: 60 }) - wide) < 1e-9);
});

test("without a distance (the card alone, or nothing measured) there is no conversion", () => {
  assert.equal(degreesToPx(10, { px_per_mm: 4, viewing_distance_cm: null }), null);
  assert.equal(degreesToPx(10, null), null);
});

test("the card starts at its width on a 96-dpi screen", () => {
  assert.equal(startingCardPx(), 324); // 85.60 mm = 3.370 in
});
