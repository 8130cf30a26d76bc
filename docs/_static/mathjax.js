// MathJax 3 for the whole site. Pages and docstrings go through
// pymdownx.arithmatex (generic), which leaves \( \) and \[ \] in
// `.arithmatex` elements; the notebooks' Markdown cells (mkdocs-jupyter) keep
// Jupyter's $ and $$, and their text sits in child elements, so the whole page
// is scanned rather than `.arithmatex` only. Code (pre, code) is never touched.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"], ["$", "$"]],
    displayMath: [["\\[", "\\]"], ["$$", "$$"]],
    processEscapes: true,
    processEnvironments: true,
  },
};
