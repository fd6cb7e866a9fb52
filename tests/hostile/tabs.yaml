# hostile (exit 2): tabs (not YAML indentation)
name:	x
	duration: 1
