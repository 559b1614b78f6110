"""robosim's benchmarks, as a suite: ``python -m perf run [NAMES] [--smoke]`` runs them and
keeps each run's figures in ``perf/results/``, ``python -m perf compare A.json B.json`` puts two
runs side by side, ``python -m perf list`` names them (perf/README.md).

Each benchmark is a module ``perf.bench_*`` (and ``perf.profile_planner``) with a ``measure``
function returning its figures, a ``SMOKE`` dict of tiny sizes, and its own command line
(``python -m perf.bench_sim --help``). Nothing runs on import.
"""
