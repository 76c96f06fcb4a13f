"""Studies built on the batched model: the library drivers of the commands and what they share.

- :mod:`.grid`, :mod:`.sweep`, :mod:`.workfolder`, :mod:`.sweep_table`: ``wbwarp sweep``
  (members of a parameter grid as chunks of one batched simulation, resumable);
- :mod:`.fitting`, :mod:`.restarts`, :mod:`.candidates`: ``wbwarp fit`` and the fits the
  other studies run;
- :mod:`.amplitude_growth`: crest-to-trough amplitude per lap from cut rows only, and the
  thesis model's growth table (simulated, row n = lap 5 + n);
- :mod:`.speeds`: ``wbwarp speeds`` (one fit per wheel speed, all speeds in one evaluator);
- the prediction studies, :mod:`.validate` (``wbwarp validate``: a held-out lap) and
  :mod:`.joint` (``wbwarp joint``: one law across speeds), with their defaults in
  :mod:`.protocols`;
- :mod:`.posterior`: ``wbwarp posterior`` (synthetic-likelihood posterior sampled with emcee);
- :mod:`.tasks`: the work of one chunk of a study, for a Dask worker.

Their figures and reports are in :mod:`wbwarp.report`. Importing this package imports
none of them (the command modules import what they use).
"""
