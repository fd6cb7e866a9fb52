# hostile (exit 2): an empty file
# error: expected a scenario
