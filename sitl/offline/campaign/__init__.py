"""Campaigns: thousands of flights over factors and random draws, on Dask, stored as Parquet, reported as paired
comparisons of the seed's claims (``tiltrotor-sim campaign``; docs/campaigns.md)."""
