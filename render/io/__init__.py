"""Files: every writer is atomic (a temporary file in the target folder, then a rename)."""
