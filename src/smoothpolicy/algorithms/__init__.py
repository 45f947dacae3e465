"""algorithms layer (see DESIGN.md)."""
