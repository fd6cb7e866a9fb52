"""The command line: ``main`` (``tdo-mj``, its parser and error handling) and one module
per command or family of commands (``commands/``)."""
