// The small DOM helpers the live blocks share: an element from attributes, a status line, a
// kicker, a unique id.

let uid = 0;
export const nextId = (prefix) => `${prefix}-${++uid}`;

export function el(tag, attrs = {}, html = "") {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === false || value == null) continue;
    if (key === "class") node.className = value;
    else if (key === "text") node.textContent = value;
    else node.setAttribute(key, value === true ? "" : value);
  }
  if (html) node.innerHTML = html;
  return node;
}

export function status(node, message, kind = "info") {
  node.textContent = message;
  node.dataset.kind = kind;
  node.hidden = !message;
}

export function kicker(text) {
  return el("p", { class: "kicker", text });
}
