# hostile: an empty file
