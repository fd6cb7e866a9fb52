# hostile (exit 2): a number, not a mapping
42
