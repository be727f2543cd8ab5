// Building the page without innerHTML: every piece of text goes in through textContent
// (text nodes), so a patient called "<img src=x onerror=alert(1)>" is shown as exactly that.

/**
 * h("button", {class: "btn", type: "button", onclick: fn}, "Save") -> HTMLButtonElement
 * props: class, dataset (object), on<event> (function), hidden/disabled/checked/value/...
 * (set as properties), everything else as attributes. Children: strings, numbers, nodes,
 * arrays of those, null/undefined/false (skipped).
 */
export function h(tag, props = {}, ...children) {
  const el = tag === "svg" || props.svg ? document.createElementNS("http://www.w3.org/2000/svg", tag)
    : document.createElement(tag);
  for (const [key, value] of Object.entries(props || {})) {
    if (value === undefined || value === null || value === false || key === "svg") continue;
    if (key === "class") el.setAttribute("class", value);
    else if (key === "dataset") Object.assign(el.dataset, value);
    else if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2), value);
    } else if (["value", "checked", "disabled", "hidden", "selected", "required",
      "readOnly", "multiple"].includes(key)) el[key] = value;
    else el.setAttribute(key, value === true ? "" : String(value));
  }
  append(el, children);
  return el;
}

/** SVG element with attributes (for the small placement diagram). */
export function s(tag, attrs = {}, ...children) {
  const el = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  append(el, children);
  return el;
}

export function append(el, children) {
  for (const c of children.flat(Infinity)) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

/** Remove all children of el (and put the given ones instead). */
export function replace(el, ...children) {
  el.replaceChildren();
  return append(el, children);
}

/** Set the text of an element (never interpreted as markup). */
export function text(el, value) {
  el.textContent = value === null || value === undefined ? "" : String(value);
  return el;
}

let uid = 0;
export function nextId(prefix = "id") {
  uid += 1;
  return `${prefix}-${uid}`;
}
