import { test } from "node:test";
import assert from "node:assert/strict";

function browser({ coarse, fine, width, height, screenMin, audio = true }) {
  globalThis.matchMedia = (q) => ({
    matches: q === "(pointer: coarse)" ? coarse : q === "(any-pointer: fine)" ? fine : false,
  });
  globalThis.screen = { width: screenMin, height: 900 };
  globalThis.window = { innerWidth: width, innerHeight: height, AudioContext: audio ? class {} : undefined };
  globalThis.document = {
    createElement: () => ({ canPlayType: (t) => (audio && t === "audio/wav" ? "maybe" : "") }),
  };
}

const { deviceType, unmet } = await import("../../static/js/requirements.js");
const t = (key, values = {}) => `${key}${JSON.stringify(values)}`;

test("device type from the pointer and the screen", () => {
  browser({ coarse: false, fine: true, width: 1000, height: 800, screenMin: 1280 });
  assert.equal(deviceType(), "desktop");
  browser({ coarse: true, fine: false, width: 390, height: 844, screenMin: 390 });
  assert.equal(deviceType(), "phone");
  browser({ coarse: true, fine: false, width: 800, height: 1000, screenMin: 800 });
  assert.equal(deviceType(), "tablet");
  browser({ coarse: true, fine: true, width: 800, height: 1000, screenMin: 800 }); // touch laptop
  assert.equal(deviceType(), "desktop");
});

test("requirements not met are named, met ones are not", () => {
  browser({ coarse: true, fine: false, width: 390, height: 844, screenMin: 390 });
  const req = { devices: ["desktop", "tablet"], min_viewport: { width: 800, height: 500 }, audio_output: true };
  const problems = unmet(req, t).map(([key]) => key);
  assert.deepEqual(problems, ["requirements.device", "requirements.viewport"]);
  assert.deepEqual(unmet({ devices: ["desktop", "phone", "tablet"], audio_output: true }, t), []);
  browser({ coarse: false, fine: true, width: 1000, height: 800, screenMin: 1280, audio: false });
  assert.deepEqual(unmet({ audio_output: true }, t).map(([key]) => key), ["requirements.audio"]);
  assert.deepEqual(unmet(null, t), []);
});
