"""The experiments: one module per experiment (run, table, report, figures)."""
