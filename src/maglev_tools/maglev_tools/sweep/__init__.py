"""Robust design: a sweep of the offline closed loop over the rig's uncertainty
(`maglev sweep`, docs/sweeps.md). Spec, cases, one case, the engines (a local process pool
or a Dask cluster), the Parquet store that resumes, and the report."""
