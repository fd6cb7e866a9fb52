# hostile (exit 2): a python tag (the safe loader refuses it)
# error: not valid YAML
name: !!python/object/apply:os.system ['echo pwned']
