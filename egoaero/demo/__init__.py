"""The assembled hand-object demo: one trajectory in the table frame that contact optimization, quality
assessment and retargeting read (format in docs/demo_format.md; file I/O in egoaero.io.demo)."""
