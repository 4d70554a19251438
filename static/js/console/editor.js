// The definition editor: a plain textarea with line numbers beside it, the lines that have
// problems marked, and a click on a problem moving the cursor to its line.
const editor = document.querySelector("[data-editor]");

if (editor) {
  const area = editor.querySelector("textarea");
  const gutter = editor.querySelector(".gutter");
  const bad = new Set(
    [...document.querySelectorAll("#issues li[data-line]")]
      .map((li) => Number(li.dataset.line))
      .filter((n) => n > 0),
  );

  const render = () => {
    const lines = area.value.split("\n").length;
    gutter.replaceChildren(
      ...Array.from({ length: lines }, (_, i) => {
        const span = document.createElement("span");
        span.textContent = String(i + 1);
        if (bad.has(i + 1)) span.className = "bad";
        return span;
      }),
    );
    gutter.scrollTop = area.scrollTop;
  };

  const goTo = (line) => {
    const lines = area.value.split("\n");
    const start = lines.slice(0, line - 1).reduce((n, l) => n + l.length + 1, 0);
    area.focus();
    area.setSelectionRange(start, start + (lines[line - 1] || "").length);
    const height = area.scrollHeight / Math.max(lines.length, 1);
    area.scrollTop = Math.max(0, (line - 4) * height);
  };

  area.addEventListener("input", render);
  // The study builder writes the text from its form (static/js/console/builder.js).
  area.addEventListener("builder:written", render);
  area.addEventListener("scroll", () => { gutter.scrollTop = area.scrollTop; });
  // Tab inserts two spaces (YAML indents with spaces); Escape then Tab leaves the field.
  let escaped = false;
  area.addEventListener("keydown", (event) => {
    if (event.key === "Escape") { escaped = true; return; }
    if (event.key === "Tab" && !event.shiftKey && !escaped && !area.readOnly) {
      event.preventDefault();
      area.setRangeText("  ", area.selectionStart, area.selectionEnd, "end");
      render();
    }
    escaped = false;
  });
  for (const link of document.querySelectorAll(".line-link")) {
    link.addEventListener("click", (event) => {
      event.preventDefault();
      goTo(Number(link.dataset.line));
    });
  }
  render();
  if (bad.size) goTo(Math.min(...bad));
}
