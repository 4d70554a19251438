// pairwise: play stimulus A, then stimulus B (each replayable if allowed), then say which is
// preferred. Records: response "A"/"B" (the server resolves it to the stimulus id), rt_ms,
// replays (both sides together) and a playback log covering both targets.

import { AnswerClock, h, waitForChoice } from "./common.js";
import { replayLog, roleOf } from "../media.js";

export const name = "pairwise";

function mergeLogs(a, b) {
  return {
    onset_lag_ms: a.onset_lag_ms,
    played_to_end: Boolean(a.played_to_end && b.played_to_end),
    stalls: (a.stalls || 0) + (b.stalls || 0),
    autoplay_blocked: Boolean(a.autoplay_blocked || b.autoplay_blocked),
    media_error: a.media_error || b.media_error || null,
    frame_clock: a.frame_clock,
    clips: [...a.clips, ...b.clips], // each side's target entry has the side as its role
    events: [...a.events.map((e) => ({ ...e, side: "A" })), ...b.events.map((e) => ({ ...e, side: "B" }))],
  };
}

/** Present one pair; resolve the answer body. */
export async function present(ctx) {
  const { block, item, t } = ctx;
  const rules = block.answer || { allowed: "after_target", replays: 0 };
  const screen = ctx.screen();
  const status = h("p", { class: "muted", id: "trial-status", text: t("pair.listen_both") });
  const sides = item.sides.map((s, i) => ({
    ...s,
    key: String(i + 1),
    log: ctx.newLog(),
    plays: 0,
    label: h("span", { class: "side-label", text: t("pair.side", { side: s.side }) }),
    playButton: h("button", { class: "replay", type: "button", disabled: true,
      "data-play": s.side }, t("pair.play", { side: s.side })),
  }));
  const buttons = sides.map((s) => ({
    value: s.side,
    key: s.key,
    el: h("button", { class: "choice", type: "button", disabled: true, "data-choice": s.side },
      h("span", { class: "label", text: t("pair.prefer", { side: s.side }) }),
      h("kbd", { text: s.key })),
  }));
  ctx.mount(h("div", { class: "trial pairwise" },
    screen,
    h("div", { class: "sides" }, ...sides.map((s) => h("div", { class: "side", id: `side-${s.side}` },
      s.label, s.playButton))),
    h("p", { class: "prompt", id: "prompt", text: block.prompt || "" }),
    status,
    h("div", { class: "choices", role: "group" }, ...buttons.map((b) => b.el))));

  const clock = new AnswerClock();
  let replays = 0;
  let busy = false;
  const playSide = async (side, log, play = 1) => {
    busy = true;
    for (const s of sides) { s.playButton.disabled = true; s.label.classList.toggle("now", s === side); }
    const role = (clip) => roleOf(clip, side.side.toLowerCase());
    try { await ctx.play(side.clips, log, { role, play }); } catch (err) { ctx.mediaProblem(err); }
    side.plays += 1;
    side.label.classList.remove("now");
    busy = false;
  };
  const refresh = () => {
    for (const s of sides) s.playButton.disabled = busy || replays >= rules.replays;
  };
  for (const s of sides) {
    s.playButton.addEventListener("click", async () => {
      if (busy || replays >= rules.replays) return;
      replays += 1;
      // A side's replay is its play 2, 3... in the side's own entries (playback.csv).
      await playSide(s, replayLog(s.log), s.plays + 1);
      refresh();
    });
  }
  const choice = waitForChoice(buttons);
  ctx.announce("live.playing");
  if (rules.allowed === "any_time") { clock.allow(); for (const b of buttons) b.el.disabled = false; }
  await playSide(sides[0], sides[0].log);
  await playSide(sides[1], sides[1].log);
  ctx.announce("live.answer");
  clock.allow();
  for (const b of buttons) b.el.disabled = false;
  status.textContent = "";
  refresh();
  const outcome = await choice;
  for (const s of sides) s.playButton.disabled = true;
  ctx.stopMedia();
  return {
    response: outcome.value,
    timed_out: false,
    ...clock.stamp(outcome.event),
    replays,
    playback: mergeLogs(sides[0].log, sides[1].log),
  };
}
