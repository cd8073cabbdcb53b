"""``hosm sweep``: grids and Monte Carlo draws over a scenario's parameters, run offline.

- :mod:`~hosm_ros.sweep.spec`: the ``--grid`` / ``--vary`` / ``--set`` syntax, the runs it
  makes (each a mapping ``{node: {parameter: value}}`` as ``hosm launch --set`` takes it) and
  their checks against the scenario's schemas, all before any run;
- :mod:`~hosm_ros.sweep.figures_of_merit`: one row of figures per run, from the functions of
  :mod:`hosm_ros.bag.metrics` on the run's arrays;
- :mod:`~hosm_ros.sweep.runner`: chunks of runs in local processes or on a Dask cluster, one
  chunk function for both;
- :mod:`~hosm_ros.sweep.table`: the rows as one Parquet (or CSV) table, the worst cases;
- :mod:`~hosm_ros.sweep.figures`: the performance map of a 2-D grid, histograms of a Monte Carlo.
"""
