# hostile: a list, not a mapping
- a
- b
