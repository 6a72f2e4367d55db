"""Compensator laws: the interface (``base``), the registry (``registry``), one module a law."""
