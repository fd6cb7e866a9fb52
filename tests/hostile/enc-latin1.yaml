# hostile: Latin-1 bytes
name: café
