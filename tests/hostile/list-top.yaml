# hostile (exit 2): a list, not a mapping
- a
- b
