// discrimination: play the trial's two or three intervals with the block's ISI between them,
// lighting up each interval as it plays (A, B, X for ABX; A, X, B for AXB; 1, 2 for
// same-different; 1, 2, 3 for oddity), then answer by click, tap or key (A/B, S/D, 1/2/3).
// The page gets the clips in playing order only: which answer is right stays on the server.
// Records: response ("A"/"B", "same"/"different" or the interval "1".."3"), rt_ms, replays
// (the whole sequence played again), timed_out, and the last interval's playback log.

import { replayLog } from "../media.js";
import { AnswerClock, h, timeLimit, trialTools, waitForChoice } from "./common.js";

export const name = "discrimination";

function label(t, method, value) {
  if (method === "abx" || method === "axb") return t(`discrimination.like_${value}`);
  if (method === "oddity") return t("discrimination.interval", { name: value });
  return t(`discrimination.${value}`);
}

function wait(ms) {
  return new Promise((resolve) => setTimeout(resolve, ms));
}

/** Present one trial; resolve the answer body (without idempotency key and seq). */
export async function present(ctx) {
  const { block, item, t } = ctx;
  const rules = block.answer || { allowed: "after_target", replays: 0 };
  const touch = document.documentElement.classList.contains("touch-only");
  const screen = ctx.screen();
  const intervals = block.intervals.map((name, i) => h("span", {
    class: "side-label interval", id: `interval-${i + 1}`, "data-interval": name,
    text: name,
  }));
  // Not live: "Playing A", "Playing B"... would be three messages during playback; the
  // runner's status line says "playing" once and "you can answer" once.
  const status = h("p", { class: "muted", id: "trial-status", text: t("discrimination.listen") });
  const buttons = block.responses.map((r) => ({
    value: r.value,
    key: r.key,
    el: h("button", { class: "choice", type: "button", disabled: true, "data-response": r.value,
      "aria-keyshortcuts": r.key.toUpperCase() },
      h("span", { class: "label", text: label(t, block.method, r.value) }),
      h("kbd", { text: r.key.toUpperCase() })),
  }));
  const tools = trialTools(t);
  tools.replay.textContent = t("discrimination.replay");
  ctx.mount(h("div", { class: "trial discrimination" },
    screen,
    h("div", { class: "sides intervals", role: "list", "aria-label": block.prompt || "" },
      ...intervals.map((el) => h("div", { class: "side", role: "listitem" }, el))),
    h("p", { class: "prompt", id: "prompt", text: block.prompt || "" }),
    status,
    h("div", { class: "choices", role: "group", "aria-label": block.prompt || t("discrimination.choose_touch") },
      ...buttons.map((b) => b.el)),
    tools.el));

  const clock = new AnswerClock();
  const log = ctx.newLog();
  let replays = 0;
  let busy = false;
  let announced = false;
  const allow = () => {
    if (!announced) ctx.announce("live.answer");
    announced = true;
    clock.allow();
    for (const b of buttons) b.el.disabled = false;
    const keys = buttons.map((b) => b.key.toUpperCase()).join(" / ");
    status.textContent = touch ? t("discrimination.choose_touch") : t("discrimination.choose", { keys });
    tools.replay.hidden = replays >= rules.replays;
    tools.replaysLeft.textContent = rules.replays - replays > 0
      ? t("trial.replays_left", { n: rules.replays - replays }) : "";
  };
  // Each interval in turn, the ISI between them; only the last is the target (its log and
  // exposure count are the trial's).
  const playAll = async (trialLog, play = 1) => {
    busy = true;
    tools.replay.disabled = true;
    try {
      for (const [i, clip] of item.clips.entries()) {
        if (i > 0) await wait(block.isi_ms);
        intervals.forEach((el, j) => {
          el.classList.toggle("now", i === j);
          if (i === j) el.setAttribute("aria-current", "true"); else el.removeAttribute("aria-current");
        });
        status.textContent = t("discrimination.playing", { name: block.intervals[i] });
        // Each interval's entry of log.clips is named by the interval ("a", "x", "1"...).
        const role = () => block.intervals[i].toLowerCase();
        await ctx.play([clip], trialLog, { role, play });
      }
    } finally {
      for (const el of intervals) { el.classList.remove("now"); el.removeAttribute("aria-current"); }
      tools.replay.disabled = false;
      busy = false;
    }
  };
  tools.replay.addEventListener("click", async () => {
    if (busy || replays >= rules.replays) return;
    replays += 1;
    for (const b of buttons) b.el.disabled = true;
    try { await playAll(replayLog(log), replays + 1); } catch (err) { ctx.mediaProblem(err); }
    allow();
  });
  const answer = waitForChoice(buttons);
  ctx.announce("live.playing");
  if (rules.allowed === "any_time") allow();
  const playing = playAll(log).then(allow, (err) => { ctx.mediaProblem(err); allow(); });
  await Promise.race([playing, answer]);
  let outcome;
  if (rules.time_limit_s) {
    await playing;
    const limit = timeLimit(rules.time_limit_s, tools.timer, t);
    outcome = await Promise.race([answer, limit.promise]);
    limit.cancel();
  } else {
    outcome = await answer;
  }
  for (const b of buttons) b.el.disabled = true;
  tools.replay.hidden = true;
  ctx.stopMedia();
  return {
    response: outcome.timedOut ? null : outcome.value,
    timed_out: Boolean(outcome.timedOut),
    ...clock.stamp(outcome.event, { timedOut: Boolean(outcome.timedOut) }),
    replays,
    playback: log,
  };
}
