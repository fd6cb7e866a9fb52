# hostile (exit 2): a python tag (the safe loader refuses it)
name: !!python/object/apply:os.system ['echo pwned']
