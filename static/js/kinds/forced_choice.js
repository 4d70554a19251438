// forced_choice: play the context clips, then the target; choose one label (click or key).
// Records: response (choice id), rt_ms, replays, timed_out, and the target's playback log.

import { AnswerClock, h, timeLimit, waitForChoice } from "./common.js";

export const name = "forced_choice";

/** Present one trial; resolve the answer body (without idempotency key and seq). */
export async function present(ctx) {
  const { block, item, t } = ctx;
  const rules = block.answer || { allowed: "after_target", replays: 0 };
  const screen = ctx.screen();
  const prompt = h("p", { class: "prompt", id: "prompt", text: block.prompt || "" });
  const status = h("p", { class: "muted", id: "trial-status", text: t("trial.wait") });
  const buttons = block.choices.map((c) => ({
    value: c.id,
    key: c.key,
    el: h("button", { class: "choice", type: "button", disabled: true, "data-choice": c.id },
      h("span", { class: "label", text: c.label }),
      c.key ? h("kbd", { text: c.key }) : null),
  }));
  const replay = h("button", { class: "replay", type: "button", hidden: true, id: "replay" },
    t("trial.replay"));
  const replaysLeft = h("span", { class: "muted small", id: "replays-left" });
  const timer = h("span", { class: "muted small", id: "time-left" });
  ctx.mount(h("div", { class: "trial forced-choice" },
    screen, prompt, status,
    h("div", { class: "choices", role: "group", "aria-label": block.prompt || "" },
      ...buttons.map((b) => b.el)),
    h("div", { class: "trial-tools" }, replay, replaysLeft, timer)));

  const clock = new AnswerClock();
  const log = ctx.newLog();
  let replays = 0;
  const allow = () => {
    clock.allow();
    for (const b of buttons) b.el.disabled = false;
    const keys = buttons.map((b) => b.key).filter(Boolean).join(", ");
    // Touch-only devices get no key hints (their <kbd> labels are hidden by the stylesheet).
    const touch = document.documentElement.classList.contains("touch-only");
    status.textContent = keys && !touch ? t("trial.choose", { keys }) : t("trial.choose_touch");
    updateReplay();
  };
  const updateReplay = () => {
    const left = rules.replays - replays;
    replay.hidden = left <= 0;
    replaysLeft.textContent = left > 0 ? t("trial.replays_left", { n: left }) : "";
  };
  replay.addEventListener("click", async () => {
    if (replays >= rules.replays) return;
    replays += 1;
    replay.disabled = true;
    updateReplay();
    try { await ctx.play([item.clips[item.clips.length - 1]], ctx.newLog()); } catch (err) { /* reported */ }
    replay.disabled = false;
  });

  const choice = waitForChoice(buttons);
  const playing = ctx.play(item.clips, log, {
    onTargetStart: rules.allowed === "any_time" ? allow : null,
  }).then(allow, (err) => {
    ctx.mediaProblem(err);
    allow();
  });
  await Promise.race([playing, choice]);
  let outcome;
  if (rules.time_limit_s) {
    await playing;
    const limit = timeLimit(rules.time_limit_s, timer, t);
    outcome = await Promise.race([choice, limit.promise]);
    limit.cancel();
  } else {
    outcome = await choice;
  }
  for (const b of buttons) b.el.disabled = true;
  ctx.stopMedia();
  return {
    response: outcome.timedOut ? null : outcome.value,
    timed_out: Boolean(outcome.timedOut),
    rt_ms: outcome.timedOut ? null : clock.rt(outcome.event),
    replays,
    presented_at: clock.presentedAt,
    answered_at: new Date().toISOString(),
    playback: log,
  };
}
