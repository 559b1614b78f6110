"""Paths: cost-to-go fields over grids of cell costs, below the world, control and benchmarks.

The contract (units, records, status names) is in :mod:`.base`; the Dijkstra wavefront in
:mod:`.wavefront`; its incremental repair (:class:`~robosim.paths.repair.CostToGo`) in
:mod:`.repair`; the cost of entering each cell of a grid of decisions, and obstacle growth, in
:mod:`.traversal`. Nothing is imported here: import the modules (their numba kernels compile,
or load from the cache, on first call).
"""
