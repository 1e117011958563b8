"""The render job farm: job files, task expansion, executors (local processes, Ray)."""
