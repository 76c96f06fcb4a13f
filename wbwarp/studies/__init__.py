"""Studies built on the batched model: sweeps, amplitude development, the speed study, reports.

- :mod:`.grid`, :mod:`.sweep`, :mod:`.workfolder`, :mod:`.sweep_plots`: ``wbwarp sweep``
  (members of a parameter grid as chunks of one batched simulation, resumable);
- :mod:`.amplitude_growth`: crest-to-trough amplitude per lap from cut rows only, and the
  thesis model's growth table (simulated, row n = lap 5 + n);
- :mod:`.speeds`, :mod:`.speeds_plots`: ``wbwarp speeds`` (one fit per wheel speed, all
  speeds in one evaluator);
- :mod:`.report`, :mod:`.report_figures`: ``wbwarp report``;
- :mod:`.posterior`, :mod:`.posterior_speeds`: ``wbwarp posterior`` (synthetic-likelihood
  posterior sampled with emcee) and its per-speed table and figure.

Importing this package imports none of them (the command modules import what they use).
"""
