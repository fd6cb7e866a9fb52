# hostile: an unclosed flow list
name: [a, b
