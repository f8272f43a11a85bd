"""Packaged scenario files (TOML)."""
