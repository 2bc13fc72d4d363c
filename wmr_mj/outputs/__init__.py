"""What leaves the process: the Rerun recording, the summary JSON, atomic file writes."""
