"""What leaves the process: the Rerun recording (``recording``), the summary JSON, the report, the results
table and atomic file writes. May import the loop (run) and everything below it; never sweep or the interfaces."""
