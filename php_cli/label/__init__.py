"""The double-edge labeller (paper Section III-B)."""
