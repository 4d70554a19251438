// Screen and device requirements of a study (`requirements` in the definition): what this
// browser does not meet, and fullscreen kept while the study runs.

/** Return "desktop", "phone" or "tablet" from the pointer and the screen size. */
export function deviceType() {
  const touchOnly = matchMedia("(pointer: coarse)").matches && !matchMedia("(any-pointer: fine)").matches;
  if (!touchOnly) return "desktop";
  return Math.min(screen.width, screen.height) < 600 ? "phone" : "tablet";
}

/** Return true on a device with touch and no mouse (key hints are useless there). */
export function touchOnly() {
  return deviceType() !== "desktop";
}

/** Return the requirements not met, as [translation key, values] pairs (empty when all are). */
export function unmet(req, t) {
  const problems = [];
  if (!req) return problems;
  const device = deviceType();
  if (req.devices && !req.devices.includes(device)) {
    problems.push(["requirements.device", {
      device: t(`device.${device}`),
      allowed: req.devices.map((d) => t(`device.${d}`)).join(", "),
    }]);
  }
  const vp = req.min_viewport;
  if (vp && (window.innerWidth < vp.width || window.innerHeight < vp.height)) {
    problems.push(["requirements.viewport", {
      width: vp.width, height: vp.height, now_width: window.innerWidth, now_height: window.innerHeight,
    }]);
  }
  if (req.audio_output) {
    const probe = document.createElement("audio");
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (!Ctx || !probe.canPlayType || !probe.canPlayType("audio/wav")) problems.push(["requirements.audio", {}]);
  }
  return problems;
}

/** Ask for fullscreen (inside a click); resolves whether the page is now fullscreen. */
export async function enterFullscreen() {
  const el = document.documentElement;
  if (!el.requestFullscreen) return false;
  try { await el.requestFullscreen(); return true; } catch (err) { return false; }
}

/** Call onExit each time the page leaves fullscreen. */
export function watchFullscreen(onExit) {
  document.addEventListener("fullscreenchange", () => {
    if (!document.fullscreenElement) onExit();
  });
}
