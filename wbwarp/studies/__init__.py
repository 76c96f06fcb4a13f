"""Studies built on the batched model: sweeps, amplitude development, the speed study, reports.

- :mod:`.grid`, :mod:`.sweep`, :mod:`.workfolder`, :mod:`.sweep_plots`: ``wbwarp sweep``
  (members of a parameter grid as chunks of one batched simulation, resumable);
- :mod:`.amplitude_growth`: crest-to-trough amplitude per lap from cut rows only, and the
  measured growth table;
- :mod:`.lockstep`, :mod:`.speeds`, :mod:`.speeds_plots`: ``wbwarp speeds`` (one PSO fit
  per wheel speed, all swarms in one batch);
- :mod:`.report`, :mod:`.report_figures`: ``wbwarp report``.

Importing this package imports none of them (the command modules import what they use).
"""
