# hostile (exit 2): an empty file
