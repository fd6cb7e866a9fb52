# hostile (exit 2): nothing here, a file of only comments
# error: expected a scenario
