"""The motion categories every stage files clips under and reports by: four, and ``unknown``
for a clip that has none (a stream from footage). The shard contract stores one per clip."""

CATEGORIES = ("idle", "locomotion", "dynamic", "edge-case", "unknown")
