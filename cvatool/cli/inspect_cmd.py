"""`cvatool inspect` (not yet written)."""
