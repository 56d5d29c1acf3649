"""Analysis layer (above protocol): arches, structure, static criteria, from arrays."""
