"""trajopt layer (see DESIGN.md)."""
