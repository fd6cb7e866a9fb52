# hostile: tabs (not YAML indentation)
name:	x
	duration: 1
