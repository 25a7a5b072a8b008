"""tiltti.validation: validation cases against published data, run by ``tiltti validate``."""
