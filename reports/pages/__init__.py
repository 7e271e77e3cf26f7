"""The report's pages, one module per page family. Each page is `draw(fig, run, stats) -> bool`
(False: the page does not apply to this run and is left out); pdf.py orders them."""
