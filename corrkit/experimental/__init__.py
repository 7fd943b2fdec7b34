"""Experimental methods: studied in ``benchmarks/`` and not on the product path (no plugin declares them)."""
