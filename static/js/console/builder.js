// The study builder: a form beside the YAML it writes, kept in step both ways.
//
// The server owns the mapping (avlab_core/definition/builder_form.py): this script renders
// the fields the page's layout describes, keeps what is typed in `form`, and asks the server
// for the YAML of the form (POST builder/yaml) or the form of the YAML (POST builder/form),
// a moment after the last keystroke. It knows no definition key itself.
import { csrfToken, h, t } from "./strings.js";

const root = document.getElementById("builder-fields");
const area = document.getElementById("definition");
const status = document.getElementById("builder-sync");
const problems = document.getElementById("builder-issues");
const layoutNode = document.getElementById("builder-layout");
const WAIT_MS = 400;

let form = null; // {study: {fields, kept}, blocks: [{fields, kept}]}
let files = [];
let sent = 0; // the number of the last request: older answers are dropped
let timer = null;
let due = null; // what the timer will run
let inFlight = null;
let uid = 0;

const layout = layoutNode ? JSON.parse(layoutNode.textContent) : null;
const base = window.location.pathname.replace(/\/(new\/builder|s\/[^/]+\/builder)$/, "");

function setState(state, text) {
  document.body.dataset.builder = state;
  status.textContent = text;
}

async function post(path, body) {
  const reply = await fetch(`${base}/builder/${path}`, {
    method: "POST",
    credentials: "same-origin",
    headers: { "Content-Type": "application/json", Accept: "application/json", "X-CSRFToken": csrfToken() },
    body: JSON.stringify(body),
  });
  return [reply.status, await reply.json()];
}

function showProblems(issues) {
  problems.replaceChildren(
    ...(issues.length
      ? issues.map((i) => h("li", {}, i.line ? `line ${i.line} ` : "", h("code", { text: i.path || "(top level)" }), `: ${i.message}`))
      : [h("li", { class: "ok", text: t("console.js.builder_no_problems") })]),
  );
}

// --- the two directions -------------------------------------------------------------------

function writeYaml() {
  clearTimeout(timer);
  timer = null;
  const n = ++sent;
  setState("pending", t("console.js.builder_pending"));
  inFlight = post("yaml", { form })
    .then(([code, body]) => {
      if (n !== sent) return;
      if (code !== 200) throw new Error(body.message || String(code));
      area.value = body.yaml;
      area.dispatchEvent(new CustomEvent("builder:written")); // the editor's line numbers
      files = body.files;
      renderFiles();
      showProblems(body.issues);
      setState("synced", t("console.js.builder_synced"));
    })
    .catch((err) => setState("failed", t("console.js.builder_failed", { message: err.message })))
    .finally(() => { if (n === sent) inFlight = null; });
}

function readYaml() {
  clearTimeout(timer);
  timer = null;
  const n = ++sent;
  setState("pending", t("console.js.builder_pending"));
  inFlight = post("form", { yaml: area.value })
    .then(([code, body]) => {
      if (n !== sent) return;
      showProblems(body.issues || []);
      if (code === 422) { setState("yaml-bad", t("console.js.builder_yaml_bad")); return; }
      if (code !== 200) throw new Error(body.message || String(code));
      form = body.form;
      files = body.files;
      render();
      setState("synced", t("console.js.builder_synced"));
    })
    .catch((err) => setState("failed", t("console.js.builder_failed", { message: err.message })))
    .finally(() => { if (n === sent) inFlight = null; });
}

function later(fn) {
  clearTimeout(timer);
  setState("pending", t("console.js.builder_pending"));
  due = fn;
  timer = setTimeout(fn, WAIT_MS);
}

const changed = () => later(writeYaml);

// --- fields -------------------------------------------------------------------------------

function labelled(desc, control) {
  const id = `bf-${++uid}`;
  control.id = id;
  return h("div", { class: "bf-field" }, h("label", { for: id }, desc.label, " ", h("code", { text: desc.key })), control);
}

// A text control for one value of `target[key]`.
function scalar(desc, target, key) {
  const value = target[key] ?? "";
  let control;
  if (desc.widget === "flag" || desc.widget === "choice") {
    const options = desc.widget === "flag"
      ? [["true", t("console.js.builder_yes")], ["false", t("console.js.builder_no")]]
      : desc.options.map((o) => [o, o]);
    control = h("select", {}, h("option", { value: "", text: t("console.js.builder_default") }),
      ...options.map(([v, label]) => h("option", { value: v, text: label, selected: v === value })));
    if (value && !options.some(([v]) => v === value)) control.append(h("option", { value, text: value, selected: true }));
    control.addEventListener("change", () => { target[key] = control.value; changed(); });
  } else {
    control = desc.widget === "long"
      ? h("textarea", { rows: String(Math.min(8, Math.max(2, value.split("\n").length))), spellcheck: "true" })
      : h("input", { type: "text", inputmode: desc.widget === "number" ? "decimal" : null, autocomplete: "off" });
    control.value = value;
    control.addEventListener("input", () => { target[key] = control.value; changed(); });
  }
  control.dataset.key = desc.key;
  return labelled(desc, control);
}

// The sub-fields of a record, those of one nested mapping ("say.text") in a fieldset of theirs.
function subFields(subs, values) {
  const out = [];
  const groups = new Map();
  for (const sub of subs) {
    const dot = sub.key.lastIndexOf(".");
    const field = scalar(sub, values, sub.key);
    if (dot < 0) { out.push(field); continue; }
    const name = sub.key.slice(0, dot);
    if (!groups.has(name)) {
      const set = h("fieldset", { class: "bf-sub" }, h("legend", {}, h("code", { text: name })));
      groups.set(name, set);
      out.push(set);
    }
    groups.get(name).append(field);
  }
  return out;
}

function group(desc, target) {
  if (typeof target[desc.key] !== "object" || target[desc.key] === null) target[desc.key] = {};
  return h("fieldset", { class: "bf-group", "data-field": desc.key }, h("legend", {}, desc.label, " ", h("code", { text: desc.key })),
    ...subFields(desc.subs, target[desc.key]));
}

function rows(desc, target, key = desc.key, subs = desc.subs) {
  if (!Array.isArray(target[key])) target[key] = [];
  const list = target[key];
  const set = h("fieldset", { class: "bf-group bf-rows", "data-field": desc.key }, h("legend", {}, desc.label, " ", h("code", { text: desc.key })));
  const draw = () => {
    set.replaceChildren(set.firstChild);
    list.forEach((row, i) => {
      const remove = h("button", { type: "button", class: "small" }, t("console.js.builder_remove"),
        h("span", { class: "visually-hidden", text: ` ${desc.key} ${i + 1}` }));
      remove.addEventListener("click", () => { list.splice(i, 1); draw(); changed(); });
      set.append(h("div", { class: "bf-row", "data-row": String(i) }, ...subFields(subs, row), h("div", { class: "bf-actions" }, remove)));
    });
    const add = h("button", { type: "button", class: "small bf-add" }, `${t("console.js.builder_add")}: `, h("code", { text: desc.key }));
    add.addEventListener("click", () => {
      list.push({});
      draw();
      const first = set.querySelectorAll(".bf-row")[list.length - 1]?.querySelector("input, select, textarea");
      if (first) first.focus();
    });
    set.append(add);
  };
  draw();
  return set;
}

function trials(desc, target) {
  if (typeof target[desc.key] !== "object" || target[desc.key] === null) {
    target[desc.key] = { mode: "factorial", factorial: {}, rows: [] };
  }
  const value = target[desc.key];
  value.factorial = value.factorial || {};
  value.rows = value.rows || [];
  const set = h("fieldset", { class: "bf-group", "data-field": desc.key }, h("legend", {}, desc.label, " ", h("code", { text: desc.key })));
  const mode = h("select", {}, ...[["factorial", t("console.js.builder_factorial")], ["listed", t("console.js.builder_listed")]]
    .map(([v, label]) => h("option", { value: v, text: label, selected: v === value.mode })));
  const body = h("div");
  const draw = () => {
    body.replaceChildren(...(value.mode === "listed"
      ? [rows({ ...desc, label: t("console.js.builder_listed") }, value, "rows", desc.subs)]
      : subFields(desc.factorial, value.factorial)));
  };
  mode.addEventListener("change", () => { value.mode = mode.value; draw(); changed(); });
  set.append(labelled({ label: t("console.js.builder_trials_mode"), key: "trials" }, mode), body);
  draw();
  return set;
}

function field(desc, values) {
  if (desc.widget === "group") return group(desc, values);
  if (desc.widget === "rows") return rows(desc, values);
  if (desc.widget === "trials") return trials(desc, values);
  return scalar(desc, values, desc.key);
}

function kept(section) {
  const entries = Object.entries(section.kept || {});
  if (!entries.length) return null;
  return h("div", { class: "bf-kept" }, h("p", { class: "small muted", text: t("console.js.builder_kept") }),
    ...entries.map(([key, yaml]) => h("pre", { "data-kept": key, text: yaml })));
}

// --- the sections -------------------------------------------------------------------------

function renderFiles() {
  const box = document.getElementById("bf-files");
  if (!box) return;
  box.replaceChildren(h("h4", { text: t("console.js.builder_files") }), h("ul", { class: "bf-file-list" },
    ...files.map((f) => h("li", { "data-clip": f.clip }, h("code", { text: f.clip }), ": ",
      f.problem ? f.problem : f.made ? t("console.js.builder_made") : t("console.js.builder_files_n", { n: f.files.length }),
      f.files.length
        ? h("details", { class: "bf-names", open: f.files.length <= 6 }, h("summary", { text: t("console.js.builder_show_files") }),
          h("ul", { class: "columns" }, ...f.files.map((name) => h("li", {}, h("code", { text: name })))))
        : null))));
}

function blockCard(block, i) {
  const fields = block.fields;
  const kind = fields.kind || "";
  const descs = layout.kinds[kind] || layout.kinds[Object.keys(layout.kinds)[0]].filter((d) => ["id", "kind", "title", "instructions"].includes(d.key));
  const card = h("section", { class: "bf-block", "data-block": String(i), "aria-label": t("console.js.builder_block", { n: i + 1 }) },
    h("h4", {}, t("console.js.builder_block", { n: i + 1 }), " ", h("code", { text: fields.id || "" }), kind ? ` (${kind})` : ""));
  for (const desc of descs) {
    const el = field(desc, fields);
    if (desc.key === "kind") {
      el.querySelector("select").addEventListener("change", () => render());
    }
    card.append(el);
  }
  const keptBox = kept(block);
  if (keptBox) card.append(keptBox);
  const actions = h("div", { class: "bf-actions" });
  const move = (to) => { const [b] = form.blocks.splice(i, 1); form.blocks.splice(to, 0, b); render(); changed(); };
  if (i > 0) actions.append(button(t("console.js.builder_up"), () => move(i - 1), fields.id));
  if (i < form.blocks.length - 1) actions.append(button(t("console.js.builder_down"), () => move(i + 1), fields.id));
  actions.append(button(t("console.js.builder_remove"), () => { form.blocks.splice(i, 1); render(); changed(); }, fields.id));
  card.append(actions);
  return card;
}

function button(text, onClick, what) {
  const b = h("button", { type: "button", class: "small" }, text, h("span", { class: "visually-hidden", text: ` ${what || ""}` }));
  b.addEventListener("click", onClick);
  return b;
}

function render() {
  const study = h("section", { class: "bf-study" }, h("h3", { text: t("console.js.builder_study") }));
  for (const desc of layout.study) {
    study.append(field(desc, form.study.fields));
    if (desc.key === "media") study.append(h("div", { id: "bf-files", class: "bf-files", "aria-live": "polite" }));
  }
  const keptBox = kept(form.study);
  if (keptBox) study.append(keptBox);
  const blocks = h("section", { class: "bf-blocks", id: "bf-blocks" }, h("h3", { text: t("console.js.builder_blocks") }),
    ...form.blocks.map(blockCard));
  const kinds = Object.keys(layout.kinds);
  const pick = h("select", {}, ...kinds.map((k) => h("option", { value: k, text: k })));
  const add = button(t("console.js.builder_add_block"), () => {
    form.blocks.push({ fields: { kind: pick.value }, kept: {} });
    render();
    changed();
    const cards = root.querySelectorAll(".bf-block");
    cards[cards.length - 1].querySelector("input").focus();
  });
  add.id = "bf-add-block";
  blocks.append(h("div", { class: "bf-add-block" }, labelled({ label: t("console.js.builder_new_kind"), key: "kind" }, pick), add));
  root.replaceChildren(study, blocks);
  renderFiles();
}

// --- start ----------------------------------------------------------------------------------

if (root && area && layout) {
  area.addEventListener("input", () => later(readYaml));
  const page = document.getElementById("builder");
  page.addEventListener("submit", async (event) => {
    if (!timer && !inFlight) return;
    event.preventDefault(); // the YAML must be the form's before it is sent
    if (timer) due();
    await inFlight;
    page.submit();
  });
  readYaml();
}
