"""``blanketgen report OUT --html``: a self-contained page to browse an output folder."""
