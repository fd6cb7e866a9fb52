# hostile (exit 2): an alias to an unknown key
name: &a x
name2: *a
