# hostile (exit 2): tabs (not YAML indentation)
# error: not valid YAML
name:	x
	duration: 1
