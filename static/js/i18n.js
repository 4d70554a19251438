// Built-in strings: the catalogue the server embeds in the page (app/translations/*.json).

/** Return t(key, values) over a catalogue; {name} placeholders are filled from values. */
export function makeTranslator(strings) {
  return (key, values = {}) => {
    const text = strings[key] ?? key;
    return text.replace(/\{(\w+)\}/g, (m, name) => (name in values ? String(values[name]) : m));
  };
}
