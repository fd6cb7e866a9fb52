# hostile (exit 2): an unclosed flow list
name: [a, b
