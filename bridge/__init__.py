"""bridge layer of ario-tamp (see DESIGN.md)."""
