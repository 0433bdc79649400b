"""Session records after the run: the record on disk, replay into Rerun, the report."""
