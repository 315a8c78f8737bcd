"""Sweeps of scenarios (lines × ambients × robot designs × strategies) on Dask distributed.

:mod:`linewalk.core.params.sweep` reads the sweep file, :mod:`linewalk.running.sweep.scenarios` expands it,
:mod:`linewalk.running.sweep.runner` runs one scenario (the engine seam), :mod:`linewalk.running.sweep.batched`
a chunk of them on the batch engine, :mod:`linewalk.running.sweep.cluster` runs them all on a cluster
into the dataset of :mod:`linewalk.running.sweep.store`; :mod:`linewalk.edge.io.sweep_report` draws and
summarises it.
"""
