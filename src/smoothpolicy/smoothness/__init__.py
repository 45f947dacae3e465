"""smoothness layer (see DESIGN.md)."""
