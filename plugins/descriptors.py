"""Manifest of built-in descriptors plugins."""

MANIFEST: list = []
