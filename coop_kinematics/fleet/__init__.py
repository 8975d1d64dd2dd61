"""Many recordings as one dataset (``analyze_bag`` over a fleet of cells, issue 22).

- ``inputs``: the command's recordings, directories of recordings and globs, expanded to
  recordings, each with its unique output name;
- ``task``: one recording analysed into ``OUT/<name>/`` (``analysis.analyze``) and added
  to the dataset ``OUT/fleet/`` (its partition of ``fleet/relative/``, its record in
  ``fleet/tasks/``), or skipped when its outputs are complete and up to date;
- ``split``: a recording longer than ``--split-minutes`` as several tasks with the outputs
  of one (a pre-pass for the pipeline's state at each cut, the parts, their joining);
- ``summary``: ``fleet/summary.parquet`` / ``summary.csv`` (one row per recording) and the
  comparison plots ``fleet/plots/*.png``;
- ``engine``: the tasks run in a standard-library process pool on this machine, with a
  progress bar over recordings.

docs/analysis.md ("Fleet analysis") describes the outputs.
"""
