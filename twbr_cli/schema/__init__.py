"""Input schemas: the located-YAML layer (lines and key paths for every value), its
readers, and the format reference generated from the declared keys. No twbr physics."""
