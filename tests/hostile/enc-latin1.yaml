# hostile (exit 2): Latin-1 bytes
name: café
