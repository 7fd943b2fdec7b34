"""Manifest of built-in wavelet_refiners plugins."""

MANIFEST: list = []
