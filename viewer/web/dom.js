// The page's elements by id, and the message box for what stops the viewer.

export const $ = (id) => document.getElementById(id);

// Text set only when it changes: each change costs the page a layout.
export function setText(id, text) {
  const e = $(id);
  if (e.textContent !== text) e.textContent = text;
}

export function showMessage(text) {
  const m = $('message');
  m.style.display = 'block';
  m.textContent = text;
}
