"""Experiments at scale: sweeps of worlds x controllers x rules x settings x seeds into a
results store, resumable, on local processes or a Dask cluster, and reports from the store.

- :mod:`.base`: the contract (a job, its key, its outcome);
- :mod:`.spec`: the sweep spec (YAML, validated strictly), made into jobs;
- :mod:`.sources`: where worlds come from (files, bundled names, BARN, Moving AI);
- :mod:`.store`: the SQLite store, one row per job;
- :mod:`.runner`: the engine: running jobs here, in local processes or on Dask, writing each
  row (``sweep``, ``bench``) or gathering the results in order (``compare``);
- :mod:`.report`: tables, confidence intervals and plots from a store;
- :mod:`.bench`: ``robosim bench barn|movingai`` as sweeps;
- :mod:`.rank`: ``robosim rank``, every controller over the suites as sweeps, ranked.

``docs/scale.md`` describes the spec, the store's schema and running on a cluster.
"""
