"""Registry of subcommands beyond ``check-model`` (filled as the package grows)."""

REGISTRY: list = []
