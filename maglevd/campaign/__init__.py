"""Campaigns: many simulated runs over a design of config keys, on Dask (README, "Campaigns").

    spec.py      the spec and its expansion into validated runs
    limits.py    the spec's pass/fail lines, the yield and its interval
    run_one.py   one run in a worker: lockstep simulation -> one row of metrics
    runner.py    the runs as batched tasks on dask.distributed
    results.py   the Parquet dataset the rows go to as they arrive
    analysis.py  yield, worst cases and sensitivity of a finished campaign
    plot.py      tornado chart, metric vs parameters, heat map
"""
