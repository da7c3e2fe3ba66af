"""perception layer of ario-tamp (see DESIGN.md)."""
