// The console's strings: the catalogue entries the page embeds (app/translations/*.json).
import { makeTranslator } from "../i18n.js";

const node = document.getElementById("console-strings");
/** t(key, values): a console string with its {placeholders} filled. */
export const t = makeTranslator(node ? JSON.parse(node.textContent) : {});

/** Return the page's CSRF token (sent as X-CSRFToken with every POST of the scripts). */
export function csrfToken() {
  const meta = document.querySelector('meta[name="csrf-token"]');
  return meta ? meta.content : "";
}

/** Create an element with attributes and children (text for strings). */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "text") el.textContent = v;
    else el.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c !== null && c !== undefined) el.append(typeof c === "string" ? document.createTextNode(c) : c);
  }
  return el;
}
