"""Benchmarks: ``python -m dapcf.bench NAME``. Figures are ratios measured side by side."""
