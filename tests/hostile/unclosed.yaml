# hostile (exit 2): an unclosed flow list
# error: not valid YAML
name: [a, b
