"""reporting layer (see DESIGN.md)."""
