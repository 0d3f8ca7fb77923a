"""Eigenstructure assignment (thesis chapter II)."""
