"""Studies built on the batched model: the library drivers of the commands and what they share.

Each driver takes a setup of values (never ``argparse``) and returns an outcome that gives its record (sweep,
validate and joint: a function of their module writes it):

- :mod:`.simulate` (``wbwarp simulate``), :mod:`.score` (``wbwarp score``);
- :mod:`.fitting` (``wbwarp fit``; its :class:`~.search.Search` in :mod:`.search`), with
  :mod:`.restarts` and :mod:`.candidates` for the fits the other studies run;
- :mod:`.landscape` (``wbwarp landscape``);
- :mod:`.sweep_study` (``wbwarp sweep``), over :mod:`.sweep_plan` (what varies), :mod:`.sweep`
  (chunks of members as batched simulations), :mod:`.workfolder` (resumable) and
  :mod:`.sweep_table` (``sweep.csv``);
- :mod:`.speeds_study` (``wbwarp speeds``: one fit per wheel speed, all speeds in one evaluator,
  :mod:`.speeds`), with :mod:`.amplitude_growth` (crest-to-trough amplitude per lap, and the
  thesis model's growth table);
- the prediction studies, :mod:`.validate` (``wbwarp validate``: a held-out lap) and
  :mod:`.joint` (``wbwarp joint``: one law across speeds), with their defaults in
  :mod:`.prediction_defaults` and what they share (seeds, laps, the stamped record) in :mod:`.prediction`;
- :mod:`.posterior_study` (``wbwarp posterior``: the synthetic-likelihood posterior of
  :mod:`.posterior`, sampled with emcee);
- :mod:`.cluster` (a Dask client for ``--scheduler``) and :mod:`.tasks` (the work of one chunk,
  for a Dask worker).

Their figures and reports are in :mod:`wbwarp.report`. Importing this package imports
none of them (the command modules import what they use).
"""
