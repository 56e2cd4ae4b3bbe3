// Renders the math pymdownx.arithmatex marks (\( \) inline, \[ \] display) with KaTeX, on every page
// the theme loads (mkdocs-material's instant navigation included).
document$.subscribe(({ body }) => {
  renderMathInElement(body, {
    delimiters: [
      { left: "\\(", right: "\\)", display: false },
      { left: "\\[", right: "\\]", display: true },
    ],
    ignoredClasses: ["highlight", "md-code"],
  });
});
