"""`cvatool convert` (not yet written)."""
