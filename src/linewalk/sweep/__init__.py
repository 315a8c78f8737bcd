"""Sweeps of scenarios (lines × ambients × robot designs × strategies) on Dask distributed.

:mod:`linewalk.params.sweep` reads the sweep file, :mod:`linewalk.sweep.scenarios` expands it,
:mod:`linewalk.sweep.runner` runs one scenario (the engine seam), :mod:`linewalk.sweep.batched`
a chunk of them on the batch engine, :mod:`linewalk.sweep.cluster` runs them all on a cluster
into the dataset of :mod:`linewalk.io.sweep_store`; :mod:`linewalk.io.sweep_report` draws and
summarises it.
"""
