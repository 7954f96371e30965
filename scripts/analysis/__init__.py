"""Post-mission tooling: reads a finished run directory; may use any package of the project."""
