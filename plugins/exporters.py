"""Manifest of built-in exporters plugins."""

MANIFEST: list = []
