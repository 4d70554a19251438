// headphone_check: the hearing check. Step "calibration": play the reference sound, set the
// volume, confirm. Steps "huggins" / "antiphase": one three-interval sound (rendered by the
// server from avlab_core/hearing.py), then choose the interval (click, tap or key 1-3).
// Records: response ("confirmed", or the interval "1".."3"), rt_ms, replays, the playback log.

import { replayLog } from "../media.js";
import { AnswerClock, h, waitForChoice } from "./common.js";

export const name = "headphone_check";

const INTERVALS = 3;

async function calibration(ctx) {
  const { item, t } = ctx;
  const screen = ctx.screen();
  const play = h("button", { class: "primary", type: "button", id: "calibration-play" }, t("hearing.play"));
  const volume = h("input", {
    type: "range", min: "0.05", max: "1", step: "0.05", value: String(ctx.volume()),
    id: "calibration-volume", "aria-label": t("hearing.volume"),
  });
  const confirm = h("button", { class: "primary", type: "button", id: "calibration-confirm", disabled: true },
    t("hearing.confirm"));
  ctx.mount(h("div", { class: "trial hearing calibration" },
    h("h1", { text: t("hearing.calibration_heading") }),
    h("p", { text: t("hearing.calibration_text") }),
    screen,
    h("div", { class: "trial-tools" }, play,
      h("label", { class: "volume" }, `${t("hearing.volume")} `, volume)),
    h("div", { class: "trial-tools" }, confirm)));
  volume.addEventListener("input", () => ctx.setVolume(Number(volume.value)));
  const clock = new AnswerClock();
  const log = ctx.newLog();
  let plays = 0;
  play.addEventListener("click", async () => {
    play.disabled = true;
    try {
      await ctx.play(item.clips, plays === 0 ? log : replayLog(log), { play: plays + 1 });
    } catch (err) { ctx.mediaProblem(err); }
    plays += 1;
    play.disabled = false;
    confirm.disabled = false;
    clock.allow();
  });
  play.focus();
  const event = await new Promise((resolve) => confirm.addEventListener("click", resolve, { once: true }));
  ctx.stopMedia();
  log.volume = ctx.volume();
  return {
    response: "confirmed", timed_out: false, ...clock.stamp(event), replays: Math.max(0, plays - 1),
    playback: log,
  };
}

async function screening(ctx) {
  const { item, block, t } = ctx;
  const screen = ctx.screen();
  const buttons = Array.from({ length: INTERVALS }, (_, i) => ({
    value: String(i + 1),
    key: String(i + 1),
    el: h("button", { class: "choice", type: "button", disabled: true, "data-choice": String(i + 1) },
      h("span", { class: "label", text: t("hearing.interval", { n: i + 1 }) }),
      h("kbd", { text: String(i + 1) })),
  }));
  const number = item.position - (block.calibration ? 1 : 0); // 0-based over all attempts
  const n = (number % block.count) + 1;
  ctx.mount(h("div", { class: "trial hearing" },
    h("p", { class: "muted", id: "hearing-count",
      text: t("hearing.trial", { n, total: block.count }) }),
    screen,
    h("p", { class: "prompt", id: "prompt", text: t(`hearing.${item.step}_prompt`) }),
    h("div", { class: "choices three", role: "group", "aria-label": t(`hearing.${item.step}_prompt`) },
      ...buttons.map((b) => b.el))));
  const clock = new AnswerClock();
  const log = ctx.newLog();
  const choice = waitForChoice(buttons);
  // Light up the interval being played, so "sound 2" means the same to everybody.
  const player = ctx.audio;
  const light = () => {
    const now = player.currentTime;
    (item.intervals || []).forEach(([start, end], i) => {
      buttons[i].el.classList.toggle("now", now >= start && now < end);
    });
  };
  player.addEventListener("timeupdate", light);
  ctx.announce("live.playing");
  try { await ctx.play(item.clips, log); } catch (err) { ctx.mediaProblem(err); }
  player.removeEventListener("timeupdate", light);
  for (const b of buttons) b.el.classList.remove("now");
  clock.allow();
  for (const b of buttons) b.el.disabled = false;
  ctx.announce("live.answer");
  const outcome = await choice;
  ctx.stopMedia();
  return {
    response: outcome.value, timed_out: false, ...clock.stamp(outcome.event), replays: 0,
    playback: log,
  };
}

/** Present one hearing-check item; resolve the answer body. */
export function present(ctx) {
  return ctx.item.step === "calibration" ? calibration(ctx) : screening(ctx);
}
