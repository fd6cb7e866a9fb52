# hostile: a number, not a mapping
42
