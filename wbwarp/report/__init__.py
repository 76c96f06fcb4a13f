"""Figures and HTML reports of output folders; figures are drawn on a matplotlib Figure (no pyplot), except the
posterior's corner plot (the ``corner`` package draws with pyplot).

``wbwarp report DIR`` (:func:`.build.build_report`), in pieces with one job each:

- :mod:`.sources`: the folder's kind and record, and the lab files and tables it names;
- :mod:`.resimulation`: a recorded run simulated again (amplitude of every lap);
- :mod:`.run_pages`, :mod:`.prediction_pages`: the figures and notes of each kind of
  folder (simulate, fit, sweep; the prediction studies validate and joint), collected in
  a :class:`.contents.Report`;
- :mod:`.html_page`: the self-contained ``report.html``;
- :mod:`.build`: the report folder written whole.

Figures (arrays in, a Figure out, or a PNG written): :mod:`.run_figures` (runs and fits),
:mod:`.prediction_figures` (validate, joint), :mod:`.sweep_figures`, :mod:`.speeds_figures`,
:mod:`.fit_figures` (the figures ``wbwarp fit`` and ``wbwarp landscape`` write),
:mod:`.posterior_figures`, and :mod:`.fields_view` (a fields store: window, figure and Rerun
recording). :mod:`.posterior_speeds` is ``python -m wbwarp.report.posterior_speeds``: the
posterior per wheel speed, one table and one figure.

Importing this package imports none of them.
"""
