"""The report: Markdown and HTML pages (`build`, `html`), tables (`tables`, `findings`, `sections`,
`lawcheck`) and figures (`figures`), and `verify`'s words and figures (`verification`), made from rows
and traces that the runs already computed.

Owns every word and picture of ``report.md``/``report.html`` and the terminal summary; imports
`cases` and the layers below `compare`, never `run` or `cli` (it computes nothing that needs a
simulation).
"""
