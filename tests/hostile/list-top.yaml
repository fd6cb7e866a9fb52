# hostile (exit 2): a list, not a mapping
# error: expected a scenario
- a
- b
