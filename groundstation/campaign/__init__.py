"""Robustness campaigns (``gcs campaign``): many flights under model error and wind, flown by the
batched engine (``sitl.batch``), spread over a Dask cluster, written as Parquet and a report."""
