# hostile (exit 2): a number, not a mapping
# error: expected a scenario
42
